# issue 12, 2026-12-24: today's defaults (`new`: manager.track_position all_views,
# manager.stable_min_support_far 5, lidar.extrinsic_refinement on) against the defaults
# before them (`before`), each sensor setup; chosen on the tuning runs (office, maze s0;
# warehouse, lab s0-1; with the two single-change variants), reported on held-out seeds 7-8
# of all four worlds and 5-6 of office and maze
# (benchmarks/experiment_targets.md, "All-views position")
before: {manager: {track_position: window, stable_min_support_far: 8}, lidar: {extrinsic_refinement: {enabled: false}}}
new: {}
new-no-refinement: {lidar: {extrinsic_refinement: {enabled: false}}}
all-views-only: {manager: {stable_min_support_far: 8}, lidar: {extrinsic_refinement: {enabled: false}}}
far-support-refinement-window: {manager: {track_position: window}}
camera-before: {sensors: camera, manager: {track_position: window, stable_min_support_far: 8}}
camera: {sensors: camera}
lidar-before: {sensors: lidar, manager: {track_position: window, stable_min_support_far: 8}, lidar: {extrinsic_refinement: {enabled: false}}}
lidar: {sensors: lidar}
