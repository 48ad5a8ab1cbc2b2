#!/usr/bin/env bash
# Install what the ROS tests need (Debian's ROS 1 packages + rosbags). Idempotent; run as root.
# The tests start and stop roscore themselves (on a free port), so nothing is left running.
# Usage: bash scripts/ci_ros.sh   (then: python -m pytest tests/io/recording tests/ros)
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python}
"$PY" -m pip install --quiet 'rosbags>=0.10'

if ! command -v roscore >/dev/null 2>&1 || ! /usr/bin/python3 -c 'import rospy, message_filters, nav_msgs' 2>/dev/null; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends \
    ros-core python3-rospy python3-message-filters python3-tf2-ros python3-tf2-msgs \
    python3-interactive-markers python3-sensor-msgs python3-visualization-msgs \
    python3-geometry-msgs python3-std-msgs python3-std-srvs python3-nav-msgs >/dev/null
fi

# artmap.ros finds Debian's rospy (in /usr/lib/python3/dist-packages) from any Python 3.11
# interpreter by appending that folder to sys.path; check that it works with this one.
"$PY" - <<'PYEOF'
from artmap.ros._env import import_rospy
rospy = import_rospy()
print("rospy", rospy.__file__)
PYEOF
