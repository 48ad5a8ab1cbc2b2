# An example site (docs/simulator.md, "World files"): a small depot with racking, a
# workbench, the site's own classes and a person walking an aisle. Every field of the
# world schema that issue 13 added is used here; `artmap simulate -w docs/worlds/depot.yaml`.
name: depot
floor: {min: [0, 0], max: [16, 10]}
walls:
  - {from: [0, 0], to: [16, 0]}
  - {from: [16, 0], to: [16, 10]}
  - {from: [16, 10], to: [0, 10]}
  - {from: [0, 10], to: [0, 0]}
  - {from: [8, 10], to: [8, 6.5]}       # a partition between the racking and the bench area

# the site's own object classes: by size (a box, an upright cylinder) or from a mesh file
# (OBJ / PLY / STL, `mesh: parts/crate.obj`, needs `pip install 'artmap[mesh]'`)
classes:
  pallet: {size: [1.2, 0.8, 0.15], material: wood}
  box: {size: [0.4, 0.3, 0.3], material: cardboard}
  extinguisher: {size: [0.18, 0.18, 0.6], shape: cylinder, material: metal}

obstacles:
  # two racks along the north wall: uprights and three shelf levels, see-through between
  - {name: rack_a, kind: rack, position: [2.5, 9.3], size: [3.0, 0.8, 2.0], levels: [0.15, 0.85, 1.55]}
  - {name: rack_b, kind: rack, position: [5.8, 9.3], size: [3.0, 0.8, 2.0], levels: [0.15, 0.85, 1.55]}
  # a workbench: a top at 0.9 m on four legs, open under it
  - {name: bench, kind: table, position: [12.0, 9.2], size: [2.0, 0.9, 0.9], material: wood}
  - {position: [12.0, 3.0], size: [0.6, 0.6, 2.5]}   # a pillar (a solid box)

objects:
  - {class: box, position: [1.8, 9.3], on: rack_a, level: 0}
  - {class: vase, position: [3.2, 9.3], on: rack_a, level: 1}
  - {class: box, position: [5.2, 9.3], on: rack_b, level: 2}
  - {class: plant, position: [6.5, 9.3], on: rack_b}              # the top level (1.55 m)
  - {class: box, position: [11.5, 9.2], on: bench}                 # on the bench's top
  - {class: extinguisher, position: [12.6, 9.2]}                  # under the bench
  - {class: pallet, position: [14.5, 1.0]}
  - {class: chair, position: [11.2, 6.6]}
  # a person walking the aisle in front of the racks and back, 0.8 m/s
  - class: person
    position: [1.5, 7.6]
    moves: {through: [[7.0, 7.6], [7.0, 5.0]], speed: 0.8, mode: back_and_forth}

random_objects:
  counts: {couch: 2, person: 2, box: 3, pallet: 2}
  class_regions:
    pallet: [{min: [9, 0.5], max: [15.5, 5]}]
    box: [{min: [9, 0.5], max: [15.5, 5]}]

path:
  speed: 0.5
  turn_rate: 0.8
  # a tour over the aisles that drives every one of them (every_edge)
  tour:
    nodes: {w: [1.5, 5.5], c: [6.0, 5.5], e: [10.0, 5.5], ne: [10.0, 7.5], se: [10.0, 2.0],
            sw: [4.0, 2.0], far: [15.0, 7.5]}
    edges: [[w, c], [c, e], [e, ne], [e, se], [se, sw], [sw, w], [ne, far]]
    start: w
    scan: [c, ne]
    every_edge: true
