name: bad_case
robot: panda
world: tabletop
steps:
  - move: {joints: [0.0, -0.5, 0.0, 0.5, 0.0, 1.57, 0.785]}
