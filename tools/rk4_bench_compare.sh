#!/usr/bin/env bash
# Paired comparison of two builds of the model's RK4 bench (`cargo bench -p gustrig-model
# --bench rk4_step --no-run` prints the executable; copy it aside per build):
#
#   tools/rk4_bench_compare.sh BEFORE_BENCH THIS_BENCH [ROUNDS]
#
# Each round runs BEFORE, THIS and BEFORE again, one process each with the stack moved by
# another 128 bytes, and divides the mean of the two BEFORE runs by THIS one, so that the
# shared machine's slow phases (seconds to minutes) fall on both sides of a ratio. Prints the
# median and quartiles of the ratios per case and instruction set.
set -euo pipefail
if [[ $# -lt 2 ]]; then
    echo "usage: $0 BEFORE_BENCH THIS_BENCH [ROUNDS]" >&2
    exit 2
fi
before=$1 this=$2 rounds=${3:-16}
for exe in "$before" "$this"; do
    [[ -x $exe ]] || { echo "$exe: not an executable bench" >&2; exit 2; }
done
[[ $rounds =~ ^[1-9][0-9]*$ ]] || { echo "ROUNDS: expected a positive integer, got '$rounds'" >&2; exit 2; }
for ((i = 0; i < rounds; i++)); do
    pad=$(printf '%*s' $((128 * i)) '')
    echo "round $i"
    GUSTRIG_BENCH_STACK_PAD=$pad "$before" --bench | sed 's/^/before /'
    GUSTRIG_BENCH_STACK_PAD=$pad "$this" --bench | sed 's/^/this /'
    GUSTRIG_BENCH_STACK_PAD=$pad "$before" --bench | sed 's/^/before2 /'
done | python3 -c '
import re, sys
rounds = []
for line in sys.stdin:
    if line.startswith("round"):
        rounds.append({})
        continue
    g = re.match(r"(\w+) rk4 step, ([^:]+): (\d+) ns/step ?(.*)", line)
    if g and rounds:
        rounds[-1][(g[1], g[2], g[4])] = int(g[3])
keys = sorted({(c, s) for r in rounds for (who, c, s) in r if who == "this"})
for case, iset in keys:
    ratios, ns = [], []
    for r in rounds:
        # A build before the instruction sets were named ran one, and says none.
        same = iset if ("before", case, iset) in r else ""
        try:
            b = 0.5 * (r[("before", case, same)] + r[("before2", case, same)])
            t = r[("this", case, iset)]
        except KeyError:
            continue
        ratios.append(b / t)
        ns.append(t)
    if not ratios:
        continue
    ratios.sort(); ns.sort()
    q = lambda v, f: v[min(len(v) - 1, int(f * len(v)))]
    print(f"{case} {iset}: before/this median {q(ratios, .5):.2f} (quartiles {q(ratios, .25):.2f}-{q(ratios, .75):.2f}) over {len(ratios)} rounds; this build {q(ns, .5)} ns/step median")
'
