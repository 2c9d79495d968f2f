#!/usr/bin/env bash
# Accuracy of the offline flutter clearance on the virtual rig: for each truth setting
# (gj_scale, damping_scale, second bi-beam mode) and seed, run fixed sweep steps at 20, 24,
# 28, 31 and 34 m/s (15-38 Hz, 4 s, 5 periods; written below),
# analyse it with `gustrig clearance --truth`, and compare the predicted flutter speed with
# the truth plant's (`gustrig flutter --truth`). Prints one line per case.
#
# Usage: tools/clearance_accuracy.sh [SEEDS...]        (default seed 1)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
bin=target/release/gustrig
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
seeds=("${@:-1}")
plan="$tmp/sweeps.toml"
{
    printf '[plan]\nname = "sweeps"\nairspeed_tolerance_mps = 0.6\n'
    for u in 20.0 24.0 28.0 31.0 34.0; do
        printf '[[point]]\nkind = "sweep"\nairspeed_mps = %s\nsupport = "l-29.7cm"\nf1_hz = 15.0\nf2_hz = 38.0\nperiod_s = 4.0\nrepeats = 5\n' "$u"
    done
} > "$plan"
cases=("0.9 1.0 false" "1.0 1.0 false" "1.1 1.0 false" "0.97 0.5 false" "0.97 1.5 false"
       "0.9 1.0 true" "1.0 1.0 true" "1.1 1.0 true")
printf '%-6s %-6s %-7s %-5s %9s %9s %9s %9s %8s\n' gj damp bibeam seed truth_mps step_max pred_mps lower_mps err_pct
for c in "${cases[@]}"; do
    read -r gj dmp bb <<<"$c"
    rig="$tmp/rig.toml"
    sed -e "s/^gj_scale = .*/gj_scale = $gj/" -e "s/^damping_scale = .*/damping_scale = $dmp/" \
        -e "s/^second_bibeam_mode = .*/second_bibeam_mode = $bb/" rig-config/duke-hale.toml > "$rig"
    uf=$("$bin" flutter --rig "$rig" --support l-29.7cm --truth --json |
        python3 -c "import json,sys; print(json.load(sys.stdin)['flutter_speed_mps'])")
    for seed in "${seeds[@]}"; do
        # A run that trips near flutter still leaves the steps it recorded.
        "$bin" run --plan "$plan" --rig "$rig" --seed "$seed" \
            --out "$tmp/s.mcap" --force --no-flutter-check >/dev/null 2>&1 || true
        "$bin" clearance "$tmp/s.mcap" --truth --json > "$tmp/c.json"
        python3 - "$gj" "$dmp" "$bb" "$seed" "$uf" "$tmp/c.json" <<'PY'
import json, sys
gj, dmp, bb, seed, uf, path = sys.argv[1:]
uf = float(uf)
c = json.load(open(path))
p, lo = c["predicted_flutter_speed_mps"], c["predicted_flutter_speed_lower_mps"]
fmt = lambda v: "none" if v is None else f"{v:.2f}"
err = "-" if p is None else f"{100 * (p / uf - 1):+.1f}"
print(f"{gj:<6} {dmp:<6} {bb:<7} {seed:<5} {uf:9.2f} {c['max_airspeed_mps']:9.2f} {fmt(p):>9} {fmt(lo):>9} {err:>8}")
PY
    done
done
