# The paper's pipeline as written (Rollo et al., Sections III-A/B), for comparisons:
# radius from the two largest of the x/y/z extents, the moving-average radius, and the
# final merge of same-class artifacts whose circles overlap (no co-visibility test, no
# cross-class merge), the surface centroid left where it is, no camera/lidar
# consistency test, fusion by the distance bands of Eq. 4-5 (no covariances), the
# Euclidean association gate, the moving average of Eq. 7 (the window's mean reported)
# and the RMS stability test,
# every mask with all its lidar points (no occlusion step between overlapping masks, the
# returns on the occupancy map's walls kept, the lidar-camera extrinsic as given).
# artmap's defaults differ there (artmap.core.params documents each); the rest is the
# same. Use: --config <this file>.
camera:
  radius_axes: largest
lidar:
  radius_axes: largest
  filter_max_removed: 1.0
  exclusive_masks: false
  static_map:
    enabled: false
  extrinsic_refinement:
    enabled: false
  ground:
    enabled: false
manager:
  stabilizer: inline
  radius_statistic: mean
  merge_distance_factor: 1.0
  separate_covisible: false
  merge_classes: false
  association: radius
  track_mean: moving_average
  track_position: window
  stability: rms
fusion:
  surface_offset: 0.0
  consistency_gate: null
  mode: paper
