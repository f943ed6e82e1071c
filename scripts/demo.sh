#!/usr/bin/env bash
# The main job: generate, identify, plot; everything lands in results/.
set -euo pipefail
PY=${1:-.venv/bin/python}
OUT=results
mkdir -p "$OUT"
export MUJOCO_GL=${MUJOCO_GL:-egl}

# each stage's wall time, and the total, printed as the demo goes and at the end
now_ms() { echo $(( $(date +%s%N) / 1000000 )); }
secs() { printf '%d.%d' $(( $1 / 1000 )) $(( ($1 % 1000) / 100 )); }
DEMO_T0=$(now_ms)
STAGE_T0=$DEMO_T0
TIMES=()
stage_done() {  # stage_done NAME: the time since the previous stage ended
  local now
  now=$(now_ms)
  TIMES+=("$(printf '%-44s %8s s' "$1" "$(secs $(( now - STAGE_T0 )))")")
  echo "   ($1: $(secs $(( now - STAGE_T0 ))) s)"
  STAGE_T0=$now
}

echo "== spinbot: identify the course's recorded dataset"
"$PY" -m spinbot identify --course --model rigid --plot "$OUT/spinbot/course" | tee "$OUT/spinbot-course.txt"
stage_done "spinbot: identify the course's dataset"

echo "== spinbot: synthetic dataset with friction, damping and rotor inertia, then grey-box identification"
"$PY" -m spinbot generate --out "$OUT/spinbot/synthetic.npz" --samples 5000 --trajectories 4 \
  --damping 0.5,0.2,0.3 --friction 1.0,0.3,2.0 --rotor-inertia 0.05 --noise u=0.05 --seed 1
stage_done "spinbot: generate a synthetic dataset"
"$PY" -m spinbot identify "$OUT/spinbot/synthetic.npz" --model full --deadband 0.3 \
  --plot "$OUT/spinbot/synthetic" | tee "$OUT/spinbot-synthetic.txt"
stage_done "spinbot: grey-box identification"

"$PY" -m spinbot render --data "$OUT/spinbot/synthetic.npz" --out "$OUT/spinbot/synthetic.mp4"
stage_done "spinbot: render the synthetic dataset"

if "$PY" -c "import gridworld" 2>/dev/null && [ -f scripts/demo-gridworld.sh ]; then
  bash scripts/demo-gridworld.sh "$PY" "$OUT"
  stage_done "gridworld (scripts/demo-gridworld.sh)"
fi
if "$PY" -c "import thrower" 2>/dev/null && [ -f scripts/demo-thrower.sh ]; then
  bash scripts/demo-thrower.sh "$PY" "$OUT"
  stage_done "thrower (scripts/demo-thrower.sh)"
fi
echo "== report: every homework question on one page"
"$PY" -m robolearn report "$OUT"
stage_done "report"
echo "== time of each stage (wall clock)"
printf '   %s\n' "${TIMES[@]}"
printf '   %-44s %8s s\n' "total" "$(secs $(( $(now_ms) - DEMO_T0 )))"
echo "== done: see $OUT/ (open $OUT/report.html)"
