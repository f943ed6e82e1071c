#!/usr/bin/env bash
# Thrower: the homework sweep 5.3b-e with the method comparison, into results/thrower/.
set -euo pipefail
PY=${1:-.venv/bin/python}
OUT=${2:-results}/thrower
mkdir -p "$OUT"
echo "== thrower 5.3b-f and the episodic policy-search family (10 trials x 2,500 episodes each)"
"$PY" -m thrower homework --out "$OUT/homework" | tee "$OUT/homework.txt"
"$PY" -m thrower rollout --from "$OUT/homework" | tee "$OUT/best_throw.txt"
echo "== thrower 5.4a: parameter-space vs action-space exploration"
"$PY" -m thrower explore --out "$OUT/exploration" | tee "$OUT/exploration.txt"
"$PY" -m thrower render --from "$OUT/homework" --out "$OUT/best_throw.mp4"
"$PY" -m thrower render --from "$OUT/homework" --iterations 0,20,60 --out "$OUT/learning.mp4"
"$PY" -m thrower bench --render | tee "$OUT/bench.txt"
if "$PY" -c "import ray" 2>/dev/null; then
  echo "== thrower tune: Ray Tune over the settings of PG and CMA-ES at the homework's budget (local Ray)"
  "$PY" -m thrower tune --ray --out "$OUT/tune" --samples 5 --trials 2 | tee "$OUT/tune.txt"
else
  echo "(Ray not installed: thrower tune skipped; pip install 'hw5-robot-learning[cluster]')"
fi
