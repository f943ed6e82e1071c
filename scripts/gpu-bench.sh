#!/usr/bin/env bash
# One GPU, one go: the MuJoCo Warp backends beside the CPU ones, for issue 21's two workloads.
#   bash scripts/gpu-bench.sh [PYTHON] [OUT]     (make gpu-bench; needs the [gpu] extra)
# Writes OUT (default results/gpu-bench): device.txt, thrower-bench.json (the homework sweep's
# batch of 1,250 throws: throws/s on both backends, Warp's compile time apart),
# thrower-homework.txt (the whole homework sweep on Warp, 125,000 throws, its wall time),
# spinbot-bench.json (100 M samples: 20,000 trajectories x 5,000 on Warp beside the CPU's
# samples/s), times.txt (each stage's wall time). Each stage has a time limit (LIMIT, seconds).
set -euo pipefail
PY=${1:-.venv/bin/python}
OUT=${2:-results/gpu-bench}
LIMIT=${LIMIT:-1800}
now_ms() { echo $(( $(date +%s%N) / 1000000 )); }
stage() {  # stage NAME FILE CMD...: CMD's stdout into OUT/FILE, its wall time into times.txt
  local name=$1 file=$2 t0 rc=0
  shift 2
  echo "== $name"
  t0=$(now_ms)
  timeout "$LIMIT" "$@" > "$OUT/$file" || rc=$?
  printf '%-34s %9.1f s  (exit %d)\n' "$name" "$(( $(now_ms) - t0 ))e-3" "$rc" | tee -a "$OUT/times.txt"
  [ "$rc" -eq 0 ] || FAILED=$((FAILED + 1))
}
FAILED=0
"$PY" -c "import warp, mujoco_warp" 2>/dev/null \
  || { echo "gpu-bench: MuJoCo Warp is not installed: pip install -e '.[gpu]'" >&2; exit 2; }
DEVICE=$("$PY" - 2>/dev/null <<'PYEOF'
import sys
from robokit.warp import load
wp, _ = load()  # quietly: no banner, no kernel-load lines
if wp.get_cuda_device_count() == 0:
    sys.exit(2)
print("warp", wp.__version__)
for d in wp.get_cuda_devices():
    print(d, d.name)
PYEOF
) || { echo "gpu-bench: no CUDA device here (the CPU benches are 'thrower bench', 'spinbot bench')" >&2; exit 2; }
mkdir -p "$OUT"
: > "$OUT/times.txt"
echo "$DEVICE" > "$OUT/device.txt"
cat "$OUT/device.txt"
(command -v nvidia-smi >/dev/null && nvidia-smi >> "$OUT/device.txt") || true
stage "thrower bench (1,250 throws)" thrower-bench.json \
  "$PY" -m thrower bench --batch 1250 --repeats 3 --warp --json
stage "thrower homework sweep on Warp" thrower-homework.txt \
  "$PY" -m thrower homework --backend warp --out "$OUT/thrower-homework"
stage "spinbot bench (100 M samples)" spinbot-bench.json \
  "$PY" -m spinbot bench --warp --warp-trajectories 20000 --repeats 1 --json
echo "results in $OUT"
[ "$FAILED" -eq 0 ] || { echo "gpu-bench: $FAILED stage(s) failed (times.txt)" >&2; exit 1; }
