#!/usr/bin/env bash
# The main job: set-up, then the full ROS 2 stack (simulator, gait controller and odometry as
# separate node processes on DDS, lockstep) running Gait 3 for 80 cycles on the roll-yaw
# model with the paper's damping (1 N m s/rad), recorded to runs/demo-gait3.mcap, with a
# summary and a plot (runs/demo-gait3.png). Extra arguments go to `rrrobot launch`.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
cd "$root"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
exec "$root/.venv/bin/rrrobot" launch --model roll_yaw --gait gait3 --cycles 80 \
  -p roll_damping:=1.0 -p yaw_damping:=1.0 \
  --record runs/demo-gait3.mcap --plot runs/demo-gait3.png "$@"
