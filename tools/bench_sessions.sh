#!/usr/bin/env bash
# Session benchmarks on the virtual rig, reported as ratios and sizes (never asserted):
#   - ten minutes of rig time (rig-config/plans/ten-minutes.toml) on the virtual clock:
#     wall time, real-time factor, log size per hour of session;
#   - replay --verify of that session: real-time factor;
#   - the report of a one-hour session (rig-config/plans/one-hour.toml): wall time.
# Usage: tools/bench_sessions.sh [OUT_DIR]   (needs about 700 MB free in OUT_DIR)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-$(mktemp -d)}
mkdir -p "$out"
cargo build --release --quiet
bin=target/release/gustrig
secs() { local t0 t1; t0=$(date +%s.%N); "$@" >/dev/null; t1=$(date +%s.%N); echo "$t1 - $t0" | bc -l; }

echo "== ten minutes of rig time, virtual clock"
t0=$(date +%s.%N)
said=$("$bin" run --plan rig-config/plans/ten-minutes.toml --out "$out/ten.mcap")
w=$(echo "$(date +%s.%N) - $t0" | bc -l)
# The run's last line: "session: FILE (N ticks, S s rig time, W s wall)".
rig_s=$(sed -n 's/.*ticks, \([0-9.]*\) s rig time.*/\1/p' <<<"$said" | tail -1)
bytes=$(stat -c %s "$out/ten.mcap")
printf 'wall %.2f s for %.1f s of rig time: %.0fx real time\n' "$w" "$rig_s" "$(echo "$rig_s / $w" | bc -l)"
printf 'log %.1f MB: %.0f MB per hour of session\n' "$(echo "$bytes / 1000000" | bc -l)" "$(echo "$bytes / 1000000 * 3600 / $rig_s" | bc -l)"

echo "== replay --verify of it"
w=$(secs "$bin" replay "$out/ten.mcap" --verify)
printf 'wall %.2f s: %.0fx real time\n' "$w" "$(echo "$rig_s / $w" | bc -l)"

echo "== report of a one-hour session"
"$bin" run --plan rig-config/plans/one-hour.toml --out "$out/hour.mcap" >/dev/null
w=$(secs "$bin" report "$out/hour.mcap" --out "$out/hour-report")
printf 'report of %.0f MB (one hour): %.2f s wall\n' "$(echo "$(stat -c %s "$out/hour.mcap") / 1000000" | bc -l)" "$w"
