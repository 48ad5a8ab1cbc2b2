# The paper's pipeline as written (Rollo et al., Sections III-A/B), for comparisons:
# radius from the two largest of the x/y/z extents, the moving-average radius, and the
# final merge of same-class artifacts whose circles overlap (no co-visibility test, no
# cross-class merge), the surface centroid left where it is, and no camera/lidar
# consistency test. artmap's defaults differ there (artmap.core.params documents
# each); the rest is the same. Use: --config <this file>.
camera:
  radius_axes: largest
lidar:
  radius_axes: largest
  filter_max_removed: 1.0
  ground:
    enabled: false
manager:
  stabilizer: inline
  radius_statistic: mean
  merge_distance_factor: 1.0
  separate_covisible: false
  merge_classes: false
fusion:
  surface_offset: 0.0
  consistency_gate: null
