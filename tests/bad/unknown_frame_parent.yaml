name: bad_case
robot: panda
world: tabletop
frames:
  wrist_cam: {parent: panda_hnd, transform: {xyz: [0.0, 0.0, 0.05]}}
steps:
  - move: ready
