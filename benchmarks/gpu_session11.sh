#!/usr/bin/env bash
# Device call (session 7): benchmarks/group_rows.py at 3e7 position-control objects (does grouping objects by
# map row pay?) on whichever card comes; then, on an H100 only, the finger re-time left over from session 6
# (gpu_session10c.sh: Fig. 6 4,096 x 3 cold, be19521 = ../.clean_base3 once, the new code twice, the gripper once).
set -u
source benchmarks/gpu_lib.sh
gpu_setup
mkdir -p $OUT/g
PYTHONPATH=/tmp/site:$PWD timeout 240 python3 -m benchmarks.group_rows --batch 30000000 --out $OUT/g 2>&1 \
  | grep -v "^WARNING\|warp" | tail -12
if nvidia-smi --query-gpu=name --format=csv,noheader | grep -q H100; then
  bash benchmarks/gpu_session10c.sh
else
  echo "not an H100: the finger re-time (gpu_session10c.sh) is not run"
fi
