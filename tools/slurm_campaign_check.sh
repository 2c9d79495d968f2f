#!/usr/bin/env bash
# A study campaign on a real (single-node) Slurm, as a lab would submit it: the study emitted
# as a job array and an afterok merge job (`--emit slurm --shards 4`), submitted with the
# emitted submit.sh, waited for, and the merged outputs compared byte for byte with the
# unsharded run. Then a replay campaign: a directory of sessions replayed with a changed rig
# file by a two-task array (`--shard auto`) and an afterok `replay merge`, against the
# unsharded table. Needs root, slurm-wlm and munge (CI installs them); starts the daemons with
# tools/slurm_local.sh and stops them on exit.
#
# Usage: tools/slurm_campaign_check.sh GUSTRIG_BINARY
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$(realpath "${1:?usage: $0 GUSTRIG_BINARY}")
work=$(mktemp -d)
# The daemons run as the munge user, who must reach their directories under it.
chmod 755 "$work"
cleanup() { tools/slurm_local.sh stop "$work/slurm" || true; rm -rf "$work"; }
trap cleanup EXIT

# An assignment, so that a failed start stops the check (an eval of nothing would not).
env_line=$(tools/slurm_local.sh start "$work/slurm")
eval "$env_line"
export SLURM_CONF

args=(nonlinearity --rig rig-config/duke-hale.toml --frequency-list-hz 5,10,15,20 \
      --settle-s 0.5 --record-s 0.5)
"$bin" study "${args[@]}" --out "$work/full" > /dev/null
"$bin" study "${args[@]}" --emit slurm --shards 4 --threads 1 --out "$work/campaign"
submitted=$(bash "$work/campaign/slurm/submit.sh")
echo "$submitted"
merge=$(sed -n 's/.*merge job \([0-9]*\).*/\1/p' <<<"$submitted")
[ -n "$merge" ] || { echo "slurm check: no merge job id in: $submitted" >&2; exit 1; }

# Without accounting, a job that has left the queue is done; the outputs say how it went.
wait_for() {
    for _ in $(seq 1 300); do
        if [ -z "$(squeue -h -j "$1" 2>/dev/null)" ]; then return 0; fi
        sleep 1
    done
    echo "slurm check: job $1 is still queued after 300 s" >&2
    squeue >&2 || true
    exit 1
}
wait_for "$merge"
for f in "$work"/full/*; do
    name=$(basename "$f")
    if ! cmp -s "$f" "$work/campaign/merged/$name"; then
        echo "slurm check: merged/$name differs from the unsharded run's" >&2
        tail -n 20 "$work"/campaign/slurm/*.log >&2 || true
        exit 1
    fi
done
echo "slurm check: 4 array tasks and the afterok merge on Slurm reproduce the unsharded study byte for byte"

# A replay campaign: three short sessions, replayed with coupled damping.
sessions="$work/sessions"
mkdir -p "$sessions"
printf '%s\n' '[plan]' 'name = "slurm-replay"' '[[point]]' 'kind = "harmonic"' \
    'airspeed_mps = 18.5' 'frequencies_hz = [12.5]' 'settle_s = 1.0' 'record_s = 1.0' \
    > "$work/plan.toml"
for seed in 1 2 3; do
    "$bin" run --plan "$work/plan.toml" --seed "$seed" --out "$sessions/run-$seed.mcap" > /dev/null
done
sed 's/damping_model = "paper"/damping_model = "coupled"/' rig-config/duke-hale.toml > "$work/coupled.toml"
"$bin" replay "$sessions" --rig "$work/coupled.toml" --table "$work/replay-full.json" > /dev/null 2>&1
{
    echo '#!/bin/bash'
    echo '#SBATCH --array=0-1'
    echo "#SBATCH --output=$work/replay-%a.log"
    echo "exec '$bin' replay '$sessions' --rig '$work/coupled.toml' --shard auto --table '$work/replay-'\$SLURM_ARRAY_TASK_ID.json"
} > "$work/replay.sbatch"
array=$(sbatch --parsable "$work/replay.sbatch")
array=${array%%;*}
rmerge=$(sbatch --parsable --dependency="afterok:$array" --output="$work/replay-merge.log" \
    --wrap "'$bin' replay merge '$work/replay-0.json' '$work/replay-1.json' --out '$work/replay-merged.json'")
rmerge=${rmerge%%;*}
wait_for "$rmerge"
if ! cmp -s "$work/replay-full.json" "$work/replay-merged.json"; then
    echo "slurm check: the merged replay table differs from the unsharded one" >&2
    tail -n 20 "$work"/replay-*.log >&2 || true
    exit 1
fi
echo "slurm check: a 2-task replay array (--shard auto) and its afterok merge reproduce the unsharded table byte for byte"
