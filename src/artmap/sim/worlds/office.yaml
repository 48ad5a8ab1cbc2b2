# Office world, modelled on the paper's simulated office (Clearpath office, Section IV-A):
# three rooms south of a corridor, an open-plan area and a meeting room north of it.
# 5 vases, 12 couches, 6 plants and 11 persons are placed at random per seed; the robot
# tours all rooms from a random start (per seed), nearest unvisited node first, and turns
# a full circle in each room.
# Schema: docs/simulator.md
name: office
floor: {min: [0.0, 0.0], max: [20.0, 14.0]}
walls:
  # outer walls
  - {from: [0, 0], to: [20, 0], thickness: 0.15, height: 2.6}
  - {from: [20, 0], to: [20, 14], thickness: 0.15, height: 2.6}
  - {from: [20, 14], to: [0, 14], thickness: 0.15, height: 2.6}
  - {from: [0, 14], to: [0, 0], thickness: 0.15, height: 2.6}
  # corridor, south side (doors at x 3.0-4.2, 10.0-11.2, 16.0-17.2)
  - {from: [0, 6], to: [3, 6], height: 2.6}
  - {from: [4.2, 6], to: [10, 6], height: 2.6}
  - {from: [11.2, 6], to: [16, 6], height: 2.6}
  - {from: [17.2, 6], to: [20, 6], height: 2.6}
  # corridor, north side (doors at x 2.0-3.5, 8.0-9.5, 15.0-16.2)
  - {from: [0, 8], to: [2, 8], height: 2.6}
  - {from: [3.5, 8], to: [8, 8], height: 2.6}
  - {from: [9.5, 8], to: [15, 8], height: 2.6}
  - {from: [16.2, 8], to: [20, 8], height: 2.6}
  # room partitions
  - {from: [7, 0], to: [7, 6], height: 2.6}
  - {from: [13, 0], to: [13, 6], height: 2.6}
  - {from: [12, 8], to: [12, 14], height: 2.6}
obstacles:  # desks and a shelf (background, not mapped)
  - {position: [5.8, 12.9], size: [1.6, 0.8, 0.75]}
  - {position: [5.8, 9.1], size: [1.6, 0.8, 0.75]}
  - {position: [11.3, 12.0], size: [0.5, 1.8, 1.9]}
  - {position: [19.3, 3.0], size: [0.5, 2.0, 1.9]}
random_objects:
  counts: {vase: 5, couch: 12, plant: 6, person: 11}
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
      corridor_west: [1.0, 7.0]
      corridor_a: [2.75, 7.0]
      corridor_b: [3.6, 7.0]
      corridor_c: [8.75, 7.0]
      corridor_d: [10.6, 7.0]
      corridor_e: [15.6, 7.0]
      corridor_f: [16.6, 7.0]
      corridor_east: [19.0, 7.0]
      room_a: [3.6, 3.0]
      room_b: [10.6, 3.0]
      room_c: [16.6, 3.0]
      open_west: [2.75, 11.0]
      open_east: [8.75, 11.0]
      meeting: [15.6, 11.0]
    edges:
      - [corridor_west, corridor_a]
      - [corridor_a, corridor_b]
      - [corridor_b, corridor_c]
      - [corridor_c, corridor_d]
      - [corridor_d, corridor_e]
      - [corridor_e, corridor_f]
      - [corridor_f, corridor_east]
      - [corridor_b, room_a]
      - [corridor_d, room_b]
      - [corridor_f, room_c]
      - [corridor_a, open_west]
      - [corridor_c, open_east]
      - [open_west, open_east]
      - [corridor_e, meeting]
    scan: [room_a, room_b, room_c, open_west, open_east, meeting]
rig:
  camera: {xyz: [0.25, 0.0, 0.45], rpy_deg: [0.0, 0.0, 0.0]}
  lidar: {xyz: [0.05, 0.0, 0.62], rpy_deg: [0.0, 0.0, 0.0]}
