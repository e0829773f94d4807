#!/usr/bin/env bash
# Device call 5: the fused Pallas estimator kernel (throughput vs vmap, agreement, roofline) and the
# sweep's peak memory per object (analytic platform). No MuJoCo needed.
set -u
export PYTHONPATH=$PWD PYTHONUNBUFFERED=1
O=${OUT:-/tmp/out}
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
python3 -c "import jax; print('jax', jax.__version__, jax.devices())"
timeout 300 python3 -m benchmarks.estimator --sections fused_check,roofline,throughput \
  --batches 1000,100000,1000000,10000000,30000000 --out $O/est 2>&1 | grep -v "^WARNING" | tail -70
timeout 200 python3 -m benchmarks.memory --objects 65536,262144 --out /tmp/mem -- --seeds 3 --u-batch 0 2>&1 | tail -4
cp /tmp/mem/memory.json $O/memory_analytic.json
