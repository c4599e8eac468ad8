#!/usr/bin/env bash
# The GPU benchmark (experiments/bench_gpu.py: 12v4 env at 1k-16k envs, DSBM and MAPPO with 8
# seeds; one table), prepared to run as it is on a lent one-GPU machine within 8 minutes, with
# that machine's own Python and JAX. The packages it lacks travel as wheels in .whl/ (made here
# by `make gpu-wheels`; the device tool's call names .whl in carry):
#
#     bash experiments/bench_gpu.sh [bench_gpu.py options]
#
# PYTHON picks the interpreter (default python3). Results go to $OUT when set (the device
# tool's output folder), else results/bench/gpu.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
SITE=/tmp/jaxauv-site
if compgen -G ".whl/*.whl" > /dev/null; then
    "$PYTHON" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
        --target "$SITE" .whl/*.whl
    export PYTHONPATH="$SITE:$PWD${PYTHONPATH:+:$PYTHONPATH}"
else
    export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"
fi
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv 2>/dev/null || true
exec "$PYTHON" experiments/bench_gpu.py --out "${OUT:-results/bench/gpu}" "$@"
