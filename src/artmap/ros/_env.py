"""Find Debian's ROS 1 Python packages from another interpreter of the same Python version."""

from __future__ import annotations

import os
import sys
from typing import Any

from artmap.errors import DependencyError

DEFAULT_ROS_PYTHONPATH = "/usr/lib/python3/dist-packages"


def import_rospy() -> Any:
    """``import rospy``; if that fails, retry with Debian's dist-packages appended to sys.path.

    Appending (not prepending) keeps this interpreter's own numpy/pydantic ahead
    of Debian's. The folder can be changed with ``ARTMAP_ROS_PYTHONPATH``
    (``os.pathsep``-separated).
    """
    try:
        import rospy

        return rospy
    except ImportError:
        pass
    extra = os.environ.get("ARTMAP_ROS_PYTHONPATH", DEFAULT_ROS_PYTHONPATH)
    for p in extra.split(os.pathsep):
        if p and os.path.isdir(p) and p not in sys.path:
            sys.path.append(p)
    try:
        import rospy

        return rospy
    except ImportError as exc:
        raise DependencyError(
            "rospy is not available; install ROS 1 (Debian: apt-get install ros-core "
            "python3-rospy python3-message-filters python3-sensor-msgs python3-std-srvs "
            "python3-visualization-msgs python3-tf2-msgs) or set ARTMAP_ROS_PYTHONPATH"
        ) from exc
