#!/usr/bin/env bash
# Device call (session 6, on an H100; not run in session 6 for want of an H100 and device time; run by gpu_session11.sh):
# finger Fig. 6 4,096 x 3 cold, the code before session 6 (../.clean_base3 = git archive be19521) once and the new code twice, then the gripper's new code once.
set -u
NEW=$PWD BASE=$(cd ../.clean_base3 && pwd) R=$PWD/benchmarks/recorded
source benchmarks/gpu_lib.sh
gpu_setup
sw 60 $BASE finger 4096 fb1; sw 60 $NEW finger 4096 fn1; same fn1 $R/umbral_finger_4096_cold_speed.csv
sw 60 $NEW finger 4096 fn2; same fn2 $R/umbral_finger_4096_cold_speed.csv
sw 60 $NEW gripper 4096 gn1; same gn1 $R/umbral_gripper_4096_speed.csv
