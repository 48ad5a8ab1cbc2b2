"""The ROS-agnostic core: geometry, 3D estimation, fusion, artifacts manager, map model.

Pure numpy (plus numba kernels); no I/O, no ROS, no config files.
"""
