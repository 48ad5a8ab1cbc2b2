# Variants for benchmarks/ablate.py: the paper's pipeline, artmap's refinements added one at
# a time, then artmap's defaults with one refinement removed at a time.
paper: src/artmap/sim/configs/paper.yaml
"+ horizontal radius":
  from: src/artmap/sim/configs/paper.yaml
  camera: {radius_axes: horizontal}
  lidar: {radius_axes: horizontal}
"+ upper-quartile radius":
  from: src/artmap/sim/configs/paper.yaml
  camera: {radius_axes: horizontal}
  lidar: {radius_axes: horizontal}
  manager: {radius_statistic: upper_quartile}
"+ co-visibility":
  from: src/artmap/sim/configs/paper.yaml
  camera: {radius_axes: horizontal}
  lidar: {radius_axes: horizontal}
  manager: {radius_statistic: upper_quartile, separate_covisible: true}
"+ merge factor 1.75":
  from: src/artmap/sim/configs/paper.yaml
  camera: {radius_axes: horizontal}
  lidar: {radius_axes: horizontal}
  manager: {radius_statistic: upper_quartile, separate_covisible: true, merge_distance_factor: 1.75}
"+ class merge":
  fusion: {surface_offset: 0.0, consistency_gate: null}
"+ surface offset":
  fusion: {consistency_gate: null}
defaults (+ consistency gate): {}
"defaults - class merge": {manager: {merge_classes: false}}
"defaults - co-visibility": {manager: {separate_covisible: false}}
"defaults - upper-quartile radius": {manager: {radius_statistic: mean}}
"defaults, max radius": {manager: {radius_statistic: max}}
"defaults - horizontal radius": {camera: {radius_axes: largest}, lidar: {radius_axes: largest}}
"defaults - surface offset": {fusion: {surface_offset: 0.0}}
