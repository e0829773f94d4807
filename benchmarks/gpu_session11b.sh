#!/usr/bin/env bash
# Device call (session 7, on an H100): the finger re-time left over from session 6 (gpu_session10c.sh), then
# benchmarks/group_rows.py at 3e7 position-control objects (gpu_session11.sh ran it on an H200 only).
set -u
nvidia-smi --query-gpu=name --format=csv,noheader
bash benchmarks/gpu_session10c.sh
mkdir -p $OUT/g
PYTHONPATH=/tmp/site:$PWD timeout 200 python3 -m benchmarks.group_rows --batch 30000000 --out $OUT/g 2>&1 \
  | grep -v "^WARNING\|warp" | tail -10
