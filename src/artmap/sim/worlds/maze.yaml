# Maze world, modelled on the paper's simulated maze (Section IV-A): a 4 x 4 grid of
# 6 m cells with 2 m openings (a perfect maze plus three loops), generated once and
# written out as wall segments. 15 vases, 13 couches, 12 plants and 12 persons are placed
# at random per seed; the robot visits every cell from a random start (nearest first)
# and turns a full circle in the dead ends and junctions.
# Schema: docs/simulator.md
name: maze
floor: {min: [0.0, 0.0], max: [24.0, 24.0]}
walls:
  - {from: [0, 0], to: [24.0, 0], thickness: 0.2, height: 2.0}
  - {from: [24.0, 0], to: [24.0, 24.0], thickness: 0.2, height: 2.0}
  - {from: [24.0, 24.0], to: [0, 24.0], thickness: 0.2, height: 2.0}
  - {from: [0, 24.0], to: [0, 0], thickness: 0.2, height: 2.0}
  - {from: [6, 0], to: [6, 6], thickness: 0.2, height: 2.0}
  - {from: [6, 6], to: [6, 8], thickness: 0.2, height: 2.0}
  - {from: [6, 10], to: [6, 12], thickness: 0.2, height: 2.0}
  - {from: [6, 12], to: [6, 14], thickness: 0.2, height: 2.0}
  - {from: [6, 16], to: [6, 18], thickness: 0.2, height: 2.0}
  - {from: [6, 18], to: [6, 20], thickness: 0.2, height: 2.0}
  - {from: [6, 22], to: [6, 24], thickness: 0.2, height: 2.0}
  - {from: [12, 0], to: [12, 2], thickness: 0.2, height: 2.0}
  - {from: [12, 4], to: [12, 6], thickness: 0.2, height: 2.0}
  - {from: [12, 6], to: [12, 8], thickness: 0.2, height: 2.0}
  - {from: [12, 10], to: [12, 12], thickness: 0.2, height: 2.0}
  - {from: [12, 12], to: [12, 18], thickness: 0.2, height: 2.0}
  - {from: [12, 18], to: [12, 20], thickness: 0.2, height: 2.0}
  - {from: [12, 22], to: [12, 24], thickness: 0.2, height: 2.0}
  - {from: [18, 0], to: [18, 2], thickness: 0.2, height: 2.0}
  - {from: [18, 4], to: [18, 6], thickness: 0.2, height: 2.0}
  - {from: [18, 6], to: [18, 8], thickness: 0.2, height: 2.0}
  - {from: [18, 10], to: [18, 12], thickness: 0.2, height: 2.0}
  - {from: [18, 12], to: [18, 18], thickness: 0.2, height: 2.0}
  - {from: [18, 18], to: [18, 20], thickness: 0.2, height: 2.0}
  - {from: [18, 22], to: [18, 24], thickness: 0.2, height: 2.0}
  - {from: [0, 6], to: [2, 6], thickness: 0.2, height: 2.0}
  - {from: [4, 6], to: [6, 6], thickness: 0.2, height: 2.0}
  - {from: [6, 6], to: [12, 6], thickness: 0.2, height: 2.0}
  - {from: [12, 6], to: [14, 6], thickness: 0.2, height: 2.0}
  - {from: [16, 6], to: [18, 6], thickness: 0.2, height: 2.0}
  - {from: [18, 6], to: [24, 6], thickness: 0.2, height: 2.0}
  - {from: [0, 12], to: [6, 12], thickness: 0.2, height: 2.0}
  - {from: [6, 12], to: [8, 12], thickness: 0.2, height: 2.0}
  - {from: [10, 12], to: [12, 12], thickness: 0.2, height: 2.0}
  - {from: [12, 12], to: [14, 12], thickness: 0.2, height: 2.0}
  - {from: [16, 12], to: [18, 12], thickness: 0.2, height: 2.0}
  - {from: [18, 12], to: [20, 12], thickness: 0.2, height: 2.0}
  - {from: [22, 12], to: [24, 12], thickness: 0.2, height: 2.0}
  - {from: [0, 18], to: [2, 18], thickness: 0.2, height: 2.0}
  - {from: [4, 18], to: [6, 18], thickness: 0.2, height: 2.0}
  - {from: [6, 18], to: [8, 18], thickness: 0.2, height: 2.0}
  - {from: [10, 18], to: [12, 18], thickness: 0.2, height: 2.0}
  - {from: [12, 18], to: [14, 18], thickness: 0.2, height: 2.0}
  - {from: [16, 18], to: [18, 18], thickness: 0.2, height: 2.0}
  - {from: [18, 18], to: [20, 18], thickness: 0.2, height: 2.0}
  - {from: [22, 18], to: [24, 18], thickness: 0.2, height: 2.0}
random_objects:
  counts: {vase: 15, couch: 13, plant: 12, person: 12}
  clearance: 0.2
  path_clearance: 0.6
  size_jitter: 0.1
path:
  speed: 0.7
  turn_rate: 1.2
  # drive up to the objects the tour barely sees (artmap.sim.coverage; docs/simulator.md)
  coverage: {enabled: true, min_views: 5}
  tour:
    nodes:
      c00: [3, 3]
      c01: [3, 9]
      c02: [3, 15]
      c03: [3, 21]
      c10: [9, 3]
      c11: [9, 9]
      c12: [9, 15]
      c13: [9, 21]
      c20: [15, 3]
      c21: [15, 9]
      c22: [15, 15]
      c23: [15, 21]
      c30: [21, 3]
      c31: [21, 9]
      c32: [21, 15]
      c33: [21, 21]
    edges:
      - [c00, c01]
      - [c01, c11]
      - [c02, c03]
      - [c02, c12]
      - [c03, c13]
      - [c10, c20]
      - [c11, c12]
      - [c11, c21]
      - [c12, c13]
      - [c13, c23]
      - [c20, c21]
      - [c20, c30]
      - [c21, c22]
      - [c21, c31]
      - [c22, c23]
      - [c23, c33]
      - [c31, c32]
      - [c32, c33]
    scan: [c00, c10, c11, c12, c13, c20, c21, c23, c30]
rig:
  camera: {xyz: [0.25, 0.0, 0.45], rpy_deg: [0.0, 0.0, 0.0]}
  lidar: {xyz: [0.05, 0.0, 0.62], rpy_deg: [0.0, 0.0, 0.0]}
