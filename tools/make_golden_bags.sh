#!/usr/bin/env bash
# Regenerate the golden bags of bags/ on purpose, after a change to the physics, the gaits,
# the controller or the odometry that is meant to change their output. The replay tests
# (tests/test_replay.py) compare the stack against these files.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
cd "$root"
rrrobot="$root/.venv/bin/rrrobot"
# 100 Hz keeps the files small; control_rate must be >= publish_rate in lockstep.
common=(-q -p publish_rate:=100.0)
"$rrrobot" simulate --model yaw --gait yaw_bracket --cycles 1 --settle 0.5 "${common[@]}" \
  -o bags/yaw_bracket_yaw.mcap
"$rrrobot" simulate --model roll_yaw --gait gait1 --cycles 1 --settle 0.5 "${common[@]}" \
  -o bags/gait1_roll_yaw.mcap
"$rrrobot" simulate --model roll_yaw --gait gait3 --duration 4.0 "${common[@]}" \
  -p roll_damping:=1.0 -p yaw_damping:=1.0 -o bags/gait3_roll_yaw_damped.mcap
"$rrrobot" simulate --model rolling --gait gait3 --duration 3.0 "${common[@]}" \
  -p kp:=20.0 -p kd:=0.4 -p roll_damping:=1.0 -p yaw_damping:=1.0 -o bags/gait3_rolling.mcap
ls -l bags/*.mcap
