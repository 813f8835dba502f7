#!/usr/bin/env bash
# The checks of the GPU path, for a machine with an NVIDIA GPU and a CUDA build of torch.
#
#     make .venv/.installed && benchmarks/gpu_check.sh [OUT]      (from the repository root)
#
# Prints the GPU that torch sees, runs the CPU-vs-CUDA equality tests and the static check
# of the hot loops, then every benchmark on cuda at smoke size and at full size. Every
# step's output is kept under OUT (default gpu_check/): send that folder back. Exits 1
# when any step failed, after running the rest; 2 when torch has no CUDA (then nothing
# here would test the GPU).
#
# GPU_CHECK_DEVICE=cpu GPU_CHECK_SMOKE_ONLY=1 runs the same steps on the CPU, smoke size
# only: a check of this script on a machine without a GPU.
set -u
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
OUT=${1:-gpu_check}
DEVICE=${GPU_CHECK_DEVICE:-cuda}
mkdir -p "$OUT"
failed=()

step() {  # step NAME COMMAND...: run it, its output on the terminal and in OUT/NAME.log
    local name=$1
    shift
    echo
    echo "== $name: $*"
    "$@" 2>&1 | tee "$OUT/$name.log"
    local status=${PIPESTATUS[0]}
    [ "$status" -eq 0 ] || failed+=("$name (exit status $status)")
}

step gpu nvidia-smi -L
step torch "$PY" -c "
import torch
from bubble_perception.device import describe_device, resolve_device
print('torch', torch.__version__, 'CUDA', torch.version.cuda)
print('cuda available:', torch.cuda.is_available(), 'devices:', torch.cuda.device_count())
for i in range(torch.cuda.device_count()):
    print(f'  cuda:{i}', torch.cuda.get_device_name(i))
print('device auto resolves to', describe_device(resolve_device('auto')))
"
if [ "$DEVICE" != cpu ] && grep -q 'cuda available: False' "$OUT/torch.log"; then
    echo "gpu_check: torch has no CUDA here (a CPU build of torch, or no driver)" >&2
    exit 2
fi

# the GPU paths against the CPU ones (tests/test_device_paths.py), and the hot loops' source
step device_tests env BUBBLE_TEST_DEVICE="$DEVICE" "$PY" -m pytest -q -rs -p no:cacheprovider \
    tests/test_device_paths.py tests/test_no_host_sync.py
step bench_smoke "$PY" benchmarks/all.py --smoke --device "$DEVICE" --json "$OUT/bench_smoke.json"
if [ "${GPU_CHECK_SMOKE_ONLY:-0}" != 1 ]; then
    step bench_full "$PY" benchmarks/all.py --device "$DEVICE" --json "$OUT/bench_full.json"
fi

echo
if [ ${#failed[@]} -ne 0 ]; then
    printf 'gpu_check: failed: %s\n' "${failed[@]}" >&2
    exit 1
fi
echo "gpu_check: every step passed; the logs and benchmark JSON are in $OUT/"
