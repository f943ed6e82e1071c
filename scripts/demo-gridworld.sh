#!/usr/bin/env bash
# Gridworld answers (5.2a-e), figures and the big-map run into results/gridworld/.
set -euo pipefail
PY=${1:-.venv/bin/python}
ROOT=${2:-results}
OUT=$ROOT/gridworld
mkdir -p "$OUT"
G="$PY -m gridworld"
# the run folders and files where the report reads them: gridworld/results.py's LAYOUT
# (finite, horizon, discounted, noisy, policy_iteration, qlearning, bench)
eval "$("$PY" -c 'import sys; from gridworld.results import shell; print(shell(sys.argv[1]))' "$ROOT")"
echo "== gridworld 5.2a: finite horizon T = 15, deterministic"
$G plot --horizon 15 --out "$finite"
$G horizon --state 9,4 | tee "${horizon%.json}.txt"
$G horizon --state 9,4 --json > "$horizon"
echo "== gridworld 5.2b/c: discounted, gamma = 0.8"
$G plot --gamma 0.8 --out "$discounted"
echo "== gridworld 5.2d: finite horizon T = 15, noisy actions"
$G plot --horizon 15 --stochastic --out "$noisy"
$G solve --horizon 15 --stochastic | tee "$noisy.txt"
echo "== gridworld 5.2e: policy iteration, and Q-learning without the model"
$G plot --gamma 0.8 --method policy --out "$policy_iteration"
$G plot --gamma 0.8 --method qlearning --seed 0 --out "$qlearning"
echo "== gridworld: a 1000 x 1000 noisy map, T = 15 (values and policy to .npz)"
$G random-map --rows 1000 --cols 1000 --seed 0 --out "$OUT/big_1000.txt"
TIMEFORMAT="whole command, start-up included: %R s"
{ time $G solve --map "$OUT/big_1000.txt" --horizon 15 --stochastic \
    --out "$OUT/big_1000_T15.npz" > "$OUT/big_1000_T15.txt"; } 2>> "$OUT/big_1000_T15.txt"
cat "$OUT/big_1000_T15.txt"
$G bench | tee "$bench"
$G bench --json > "${bench%.txt}.json"
