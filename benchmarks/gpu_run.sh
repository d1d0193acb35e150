#!/usr/bin/env bash
# Everything a GPU machine runs in one call: install the package with the CUDA extra into a fresh
# virtualenv, check that JAX sees the GPUs, then the train benchmark (single-example steps, and
# batched steps by batch size on 1 device and on all of them) and the core benchmark.
#
#     bash benchmarks/gpu_run.sh            # from the repository root; meshes in ../shared/meshes
#     JAXDENOISE_MESHES=/path/to/meshes CUDA_EXTRA=cuda13 bash benchmarks/gpu_run.sh
#
# Results land as benchmarks/results/train_gpu.json and core_gpu.json (core.json, the CPU
# numbers, is left as it was), and are copied to $OUT when that is set (the device tool's folder).
set -euo pipefail
cd "$(dirname "$0")/.."
extra="${CUDA_EXTRA:-cuda12}"
venv="${GPU_VENV:-.venv-gpu}"
[ -d "$venv" ] || python3 -m venv "$venv"
. "$venv/bin/activate"
pip install -q --upgrade pip
pip install -q -e ".[$extra,test]"
python -c "import jax; print(jax.__version__, jax.devices()); assert jax.default_backend() == 'gpu', 'no GPU'"
gpus=$(python -c "import jax; print(jax.local_device_count())")
devices="1"
[ "$gpus" -gt 1 ] && devices="1 $gpus"
python -m benchmarks.bench_train --name train_gpu --sizes 5000 10000 20000 --sampled 4000 \
    --batches 1 2 4 8 --devices $devices --batch-patch-faces 20000 --batch-sampled 4000
cp benchmarks/results/core.json /tmp/core_cpu.json 2>/dev/null || true
python -m benchmarks.bench_core
mv benchmarks/results/core.json benchmarks/results/core_gpu.json
[ -f /tmp/core_cpu.json ] && cp /tmp/core_cpu.json benchmarks/results/core.json
if [ -n "${OUT:-}" ]; then
    cp benchmarks/results/train_gpu.json benchmarks/results/core_gpu.json "$OUT"/
fi
echo "wrote benchmarks/results/train_gpu.json and core_gpu.json"
