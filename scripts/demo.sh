#!/usr/bin/env bash
# The main job: generate, identify, plot; everything lands in results/.
set -euo pipefail
PY=${1:-.venv/bin/python}
OUT=results
mkdir -p "$OUT"
export MUJOCO_GL=${MUJOCO_GL:-egl}

echo "== spinbot: identify the course's recorded dataset"
"$PY" -m spinbot identify --course --model rigid --plot "$OUT/spinbot/course" | tee "$OUT/spinbot-course.txt"

echo "== spinbot: synthetic dataset with friction, damping and rotor inertia, then grey-box identification"
"$PY" -m spinbot generate --out "$OUT/spinbot/synthetic.npz" --samples 5000 --trajectories 4 \
  --damping 0.5,0.2,0.3 --friction 1.0,0.3,2.0 --rotor-inertia 0.05 --noise u=0.05 --seed 1
"$PY" -m spinbot identify "$OUT/spinbot/synthetic.npz" --model full --deadband 0.3 \
  --plot "$OUT/spinbot/synthetic" | tee "$OUT/spinbot-synthetic.txt"

"$PY" -m spinbot render --data "$OUT/spinbot/synthetic.npz" --out "$OUT/spinbot/synthetic.mp4"

if "$PY" -c "import gridworld" 2>/dev/null && [ -f scripts/demo-gridworld.sh ]; then
  bash scripts/demo-gridworld.sh "$PY" "$OUT"
fi
if "$PY" -c "import thrower" 2>/dev/null && [ -f scripts/demo-thrower.sh ]; then
  bash scripts/demo-thrower.sh "$PY" "$OUT"
fi
echo "== report: every homework question on one page"
"$PY" -m robolearn report "$OUT"
echo "== done: see $OUT/ (open $OUT/report.html)"
