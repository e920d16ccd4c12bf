name: bad_case
robot: panda
world: tabletop
regions:
  bin: {center: [0.5, 0.25], size: [0.1, 0.1, 0.1]}
steps:
  - move: ready
