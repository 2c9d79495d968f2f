#!/usr/bin/env bash
# Accuracy of the flutter-speed estimate against how close to flutter the data goes: for each
# truth setting and seed, sweep steps at 50-90 % of the truth plant's flutter speed
# (`gustrig flutter --truth`), then the margin fit with the steps up to 60, 70, 80, 85 and 90 %
# only (`gustrig clearance --up-to-mps`). One line per case and fraction: the margin fit's
# flutter speed, its lower bound, the error and whether the bound is below the truth; then the
# same for the updated model (fourth estimate).
#
# Usage: [LAST=N] tools/clearance_fractions.sh [SEEDS...]   (default seed 1; LAST: fit only the
# last N steps, gustrig clearance --last-steps; GUST scales the truth plant's gust,
# truth.gust_amplitude_scale; F1, F2 the sweep's gust frequencies, default 15-38 Hz: 8-19 Hz
# excites the band with the gust's second harmonic, as the shipped clearance plan does)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
bin=target/release/gustrig
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
seeds=("${@:-1}")
cases=("0.97 1.0 true" "0.9 1.0 false" "1.0 1.0 false" "1.1 1.0 false" "0.97 0.5 false"
       "0.97 1.5 false")
# CASES="gj damp bibeam;..." runs only those truth settings.
if [ -n "${CASES:-}" ]; then IFS=';' read -ra cases <<<"$CASES"; fi
printf '%-5s %-5s %-6s %-4s %8s %5s %8s %8s %7s %-11s %8s %8s %7s %s\n' gj damp bibeam seed truth_UF upto pred lower err bound_below updated upd_lower upd_err upd_below
for c in "${cases[@]}"; do
    read -r gj dmp bb <<<"$c"
    rig="$tmp/rig.toml"
    sed -e "s/^gj_scale = .*/gj_scale = $gj/" -e "s/^damping_scale = .*/damping_scale = $dmp/" \
        -e "s/^second_bibeam_mode = .*/second_bibeam_mode = $bb/" ${GUST:+-e "s/^gust_amplitude_scale = .*/gust_amplitude_scale = $GUST/"} rig-config/duke-hale.toml > "$rig"
    uf=$("$bin" flutter --rig "$rig" --support l-29.7cm --truth --json |
        python3 -c "import json,sys; print(json.load(sys.stdin)['flutter_speed_mps'])")
    python3 - "$uf" "${F1:-15.0}" "${F2:-38.0}" > "$tmp/plan.toml" <<'PY'
import sys
uf, f1, f2 = map(float, sys.argv[1:4])
print('[plan]\nname = "fractions"\nairspeed_tolerance_mps = 0.6')
for f in (0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9):
    print(f'[[point]]\nkind = "sweep"\nairspeed_mps = {round(f * uf, 2)}\nsupport = "l-29.7cm"\n'
          f'f1_hz = {f1}\nf2_hz = {f2}\nperiod_s = 4.0\nrepeats = 5')
PY
    for seed in "${seeds[@]}"; do
        # A run that trips near flutter keeps the steps it recorded.
        "$bin" run --plan "$tmp/plan.toml" --rig "$rig" --seed "$seed" --out "$tmp/s.mcap" \
            --force --no-flutter-check >/dev/null 2>&1 || true
        for f in 0.6 0.7 0.8 0.85 0.9; do
            upto=$(python3 -c "print($f * $uf + 0.3)")
            "$bin" clearance "$tmp/s.mcap" --truth --json --up-to-mps "$upto" --last-steps "${LAST:-0}" > "$tmp/c.json" 2>/dev/null || echo '{}' > "$tmp/c.json"
            python3 - "$gj" "$dmp" "$bb" "$seed" "$uf" "$f" "$tmp/c.json" <<'PY'
import json, sys
gj, dmp, bb, seed, uf, f, path = sys.argv[1:]
uf = float(uf)
c = json.load(open(path))
p, lo = c.get("predicted_flutter_speed_mps"), c.get("predicted_flutter_speed_lower_mps")
fmt = lambda v: "none" if v is None else f"{v:.2f}"
err = "-" if p is None else f"{100 * (p / uf - 1):+.1f}%"
below = "-" if lo is None else ("yes" if lo < uf else "NO")
u = c.get("model_update") or {}
up, ulo = u.get("flutter_speed_mps"), u.get("flutter_speed_lower_mps")
uerr = "-" if up is None else f"{100 * (up / uf - 1):+.1f}%"
ubelow = "-" if ulo is None else ("yes" if ulo < uf else "NO")
print(f"{gj:<5} {dmp:<5} {bb:<6} {seed:<4} {uf:8.2f} {float(f):5.2f} {fmt(p):>8} {fmt(lo):>8} {err:>7} {below:<11} {fmt(up):>8} {fmt(ulo):>8} {uerr:>7} {ubelow}")
PY
        done
    done
done
