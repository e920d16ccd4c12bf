name: bad_case
robot: panda
world: tabletop
steps:
  - move: {pose: {xyz: [0.4, 0.0, 0.3]}, ik_seed: rady}
