#!/usr/bin/env bash
# The main job: set-up, then Gait 3 for 80 cycles on the roll-yaw model with roll and yaw
# damping 1 N m s/rad (the paper's Sec. 3.2.3 run), recorded to runs/demo-gait3.mcap, with
# a summary and a plot (runs/demo-gait3.png). Extra arguments go to `rrrobot simulate`.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
cd "$root"
exec "$root/.venv/bin/rrrobot" simulate --model roll_yaw --gait gait3 --cycles 80 \
  -p roll_damping:=1.0 -p yaw_damping:=1.0 \
  --output runs/demo-gait3.mcap --plot runs/demo-gait3.png "$@"
