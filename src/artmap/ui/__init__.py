"""The operator UI (paper Section III-C): the artifacts on the map, Go To, Delete, Relabel, Restore.

- :mod:`artmap.ui.editor`: the map editor service shared by the web page and Rviz.
- :mod:`artmap.ui.sinks`: where goals go (goals log, ROS 1 topic, rosbridge).
- :mod:`artmap.ui.server`: the web app (``artmap ui``; needs ``artmap[ui]``).
- :mod:`artmap.ui.occupancy`: map_server occupancy maps.

Importing this package needs no web or ROS packages. See ``docs/ui.md``.
"""
