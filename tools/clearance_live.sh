#!/usr/bin/env bash
# The live flutter clearance on the virtual rig over truth settings and sensor-noise seeds: for
# each case, run rig-config/plans/flutter-clearance.toml (the margin rule decides every step),
# and compare the highest cleared step and the last estimates with the truth plant's flutter
# speed (`gustrig flutter --truth`). One line per case; "reached" is highest step / truth U_F.
#
# Usage: [MARGIN=1.15] tools/clearance_live.sh [SEEDS...]   (default seed 1; MARGIN overrides
# safety.clearance_margin, MIN_ZETA safety.min_damping_ratio, PLAN the plan file; GUST scales the truth plant's gust, truth.gust_amplitude_scale)
set -euo pipefail
cd "$(dirname "$0")/.."
# BIN: a gustrig binary to use as it is (no build).
if [ -z "${BIN:-}" ]; then cargo build --release -q; fi
bin=${BIN:-target/release/gustrig}
plan=${PLAN:-rig-config/plans/flutter-clearance.toml}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
seeds=("${@:-1}")
cases=("0.97 1.0 true" "0.9 1.0 false" "1.0 1.0 false" "1.1 1.0 false" "0.97 0.5 false"
       "0.97 1.5 false" "0.9 1.0 true" "1.1 1.0 true")
# CASES="gj damp bibeam;..." runs only those truth settings.
if [ -n "${CASES:-}" ]; then IFS=';' read -ra cases <<<"$CASES"; fi
printf '%-5s %-5s %-6s %-4s %8s %8s %8s %8s %8s %8s %8s %8s  %s\n' gj damp bibeam seed truth_UF max_step reached pred lower updated upd_low model end
for c in "${cases[@]}"; do
    read -r gj dmp bb <<<"$c"
    rig="$tmp/rig.toml"
    sed -e "s/^gj_scale = .*/gj_scale = $gj/" -e "s/^damping_scale = .*/damping_scale = $dmp/" \
        -e "s/^second_bibeam_mode = .*/second_bibeam_mode = $bb/" ${MARGIN:+-e "s/^clearance_margin = .*/clearance_margin = $MARGIN/"} ${MIN_ZETA:+-e "s/^min_damping_ratio = .*/min_damping_ratio = $MIN_ZETA/"} ${GUST:+-e "s/^gust_amplitude_scale = .*/gust_amplitude_scale = $GUST/"} rig-config/duke-hale.toml > "$rig"
    uf=$("$bin" flutter --rig "$rig" --support l-29.7cm --truth --json |
        python3 -c "import json,sys; print(json.load(sys.stdin)['flutter_speed_mps'])")
    for seed in "${seeds[@]}"; do
        "$bin" run --plan "$plan" --rig "$rig" --seed "$seed" \
            --out "$tmp/s.mcap" --force >/dev/null 2>&1 || true
        python3 - "$gj" "$dmp" "$bb" "$seed" "$uf" "$tmp/s.mcap" <<'PY'
import json, sys
from mcap.reader import make_reader
gj, dmp, bb, seed, uf, path = sys.argv[1:]
uf = float(uf)
steps, end = [], "?"
with open(path, "rb") as f:
    for _, ch, m in make_reader(f).iter_messages(topics=["/clearance/step", "/controller/events"]):
        d = json.loads(m.data)
        if ch.topic == "/clearance/step":
            steps.append(d)
        elif d.get("event") == "tripped":
            end = "trip: " + d.get("text", "")
        elif d.get("event") == "clearance_ended":
            end = d["reason"]
if not steps:
    print(f"{gj:<5} {dmp:<5} {bb:<6} {seed:<4} {uf:8.2f}  no steps ({end})")
    sys.exit(0)
top = max(s["airspeed_mps"] for s in steps)
last = steps[-1]
u = last.get("model_update") or {}
fmt = lambda v: "none" if v is None else f"{v:.2f}"
print(f"{gj:<5} {dmp:<5} {bb:<6} {seed:<4} {uf:8.2f} {top:8.2f} {100*top/uf:7.1f}% "
      f"{fmt(last['predicted_flutter_speed_mps']):>8} {fmt(last['predicted_flutter_speed_lower_mps']):>8} "
      f"{fmt(u.get('flutter_speed_mps')):>8} {fmt(u.get('flutter_speed_lower_mps')):>8} "
      f"{fmt(last['model_flutter_speed_mps']):>8}  {end}")
PY
    done
done
