#!/usr/bin/env bash
# The GPU benchmark (experiments/bench_gpu.py: 12v4 env at 1k-16k envs, DSBM and MAPPO with 8
# seeds; one table), run as it is on a one-GPU machine that has its own Python and JAX but no
# network. The packages it lacks travel as wheels in .whl/ (`make gpu-wheels` builds them on a
# machine with network; copy .whl/ along with the repository):
#
#     bash experiments/bench_gpu.sh [bench_gpu.py options]
#
# PYTHON picks the interpreter (default python3). Results go to $OUT when set, else
# results/bench/gpu.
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
