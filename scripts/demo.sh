#!/usr/bin/env bash
# The main job: set-up, then the full ROS 2 stack (simulator, gait controller and odometry,
# composed in one process on DDS, lockstep) running Gait 3 for 80 cycles on the rolling model
# (the robot on its round hull, rolling without slip under gravity) with the paper's roll and
# yaw damping (1 N m s/rad) and this model's PD gains (kp 20, kd 0.4: the legs carry their
# weight), recorded to runs/demo-gait3.mcap, with a summary (true translation, eq.-(5)
# estimate and its error, rest-equivalent position) and a plot (runs/demo-gait3.png: true x-y
# path, rest-equivalent path, eq.-(5) estimate, attitude histories). Extra arguments go to
# `rrrobot launch`. Not exec: the launcher's bring_up_s counts from its own process's start,
# which must not be this script's (set-up included).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
cd "$root"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
"$root/.venv/bin/rrrobot" launch --model rolling --gait gait3 --cycles 80 \
  -p kp:=20.0 -p kd:=0.4 -p roll_damping:=1.0 -p yaw_damping:=1.0 \
  --record runs/demo-gait3.mcap --plot runs/demo-gait3.png "$@"
