"""Live ROS adapters: the ``artmap`` node (ROS 1 now; ROS 2 would be a thin sibling file).

All ROS imports live in this package, inside the node modules: ``import
artmap.ros`` itself needs no ROS. The ROS-independent parts (message
conversion, TF buffer, frame assembly, markers) are in
:mod:`artmap.io.recording` and :mod:`artmap.ros.live`, so a ROS 2 node only
wires its subscriptions to :class:`artmap.ros.live.LiveMapper`. See ``docs/ros.md``.
"""

from artmap.ros.live import LiveMapper, NodeParams

__all__ = ["LiveMapper", "NodeParams"]
