#!/usr/bin/env bash
# Create .venv at the repository root with the pinned dependencies (ROS 2 Jazzy wheels
# included) and the workspace packages. Safe to re-run: it does nothing when the
# requirements and package metadata have not changed since the last successful run.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
python="${PYTHON:-python3}"
packages=(rrrobot_msgs_py rrrobot_bags rrrobot_sim rrrobot_gaits rrrobot_estimator rrrobot_bringup)

inputs=("$root/requirements.txt" "$root/requirements-dev.txt")
for pkg in "${packages[@]}"; do
  inputs+=("$root/src/$pkg/setup.py" "$root/src/$pkg/setup.cfg" "$root/src/$pkg/package.xml")
done
want="$(cat "${inputs[@]}" | sha256sum | cut -d' ' -f1)"
stamp="$venv/.rrrobot-setup"

if [[ -x "$venv/bin/python" && -f "$stamp" && "$(cat "$stamp")" == "$want" ]]; then
  exit 0
fi
echo "setup: installing into $venv (the first run takes two to three minutes)" >&2
[[ -x "$venv/bin/python" ]] || "$python" -m venv "$venv"
# Some machines' pip configuration names local indexes that do not exist; pip warns about each
# of them for every package. Those lines say nothing about this install, so they are dropped.
quiet_pip() {
  "$venv/bin/python" -m pip "$@" --quiet --disable-pip-version-check 2>&1 \
    | { grep -v "^WARNING: Location 'file:" || true; }
}
quiet_pip install -r "$root/requirements-dev.txt"
editable=()
for pkg in "${packages[@]}"; do editable+=(-e "$root/src/$pkg"); done
quiet_pip install --no-deps --no-build-isolation "${editable[@]}"
"$venv/bin/python" -c "import rclpy, sensor_msgs.msg, rrrobot_bringup" \
  || { echo "setup: the environment does not import rclpy; see ROS-ON-PYPI notes" >&2; exit 1; }
echo "$want" > "$stamp"
echo "setup: done; 'source .venv/bin/activate' puts rrrobot on PATH" >&2
