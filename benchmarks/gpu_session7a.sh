#!/usr/bin/env bash
# Device call A (session 3): the fused kernel. Agreement with vmap for the three input kinds, configuration
# grid on force / shared-levels / position inputs at 3e7, Nsight Compute counters of the default config on
# each input kind, vmap baselines at 3e7 in the same call. (As run in session 3 the configs also had the
# paired-row and unroll variants, since removed; their rows are in benchmarks/recorded/fused_tune1_h100.json.)
set -u
export PYTHONPATH=$PWD PYTHONUNBUFFERED=1
O=${OUT:-/tmp/out}
nvidia-smi --query-gpu=name,memory.total,clocks.sm,clocks.max.sm --format=csv,noheader
python3 -c "import jax; print('jax', jax.__version__, jax.devices())"
timeout 60 python3 -m benchmarks.estimator --sections fused_check --out $O/check 2>&1 | grep -v "^WARNING" | tail -3
timeout 150 python3 -m benchmarks.fused_tune --grid --inputs force --batches 30000000 --out $O/grid_force 2>&1 | grep -v "^WARNING" | tail -40
SUB="32,16,2,0;64,16,4,0;128,16,4,0;128,8,4,0;64,32,4,0;128,32,8,0;32,32,2,0;256,16,8,0;64,4,1,0;256,4,4,0;64,8,2,0;32,8,1,0"
timeout 80 python3 -m benchmarks.fused_tune --grid --inputs shared --configs "$SUB" --batches 30000000 --out $O/grid_shared 2>&1 | grep -v "^WARNING" | tail -14
timeout 80 python3 -m benchmarks.fused_tune --grid --inputs position --configs "$SUB" --batches 30000000 --out $O/grid_position 2>&1 | grep -v "^WARNING" | tail -16
NCU=$(command -v ncu || ls /opt/nvidia/nsight-compute/*/ncu 2>/dev/null | head -1)
echo "ncu: $NCU"
for kind in force shared position; do
  timeout 75 $NCU --clock-control none --kernel-name regex:estimate_fused --launch-skip 2 --launch-count 1 \
    --set full -o $O/ncu_$kind python3 -m benchmarks.fused_tune --one 32,16,2,0 --inputs $kind --batches 10000000 2>&1 | tail -2
  $NCU --import $O/ncu_$kind.ncu-rep --page details > $O/ncu_$kind.txt 2>&1
  $NCU --import $O/ncu_$kind.ncu-rep --page source --csv --print-source sass > $O/ncu_${kind}_sass.csv 2>&1
  grep -E "Duration|Throughput|Issue Slots|Executed Ipc|No Eligible|Registers Per|Achieved Occupancy|Theoretical Occ|L1/TEX Hit|Warp Cycles Per Issued" $O/ncu_$kind.txt | head -24
done
timeout 90 python3 -m benchmarks.estimator --sections throughput --batches 30000000 --no-fused --out $O/vmap 2>&1 | grep -v "^WARNING" | tail -8
