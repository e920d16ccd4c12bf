name: bad_case
robot: panda
world: tabletop
steps:
  - detect_grasps: {camera: ovrhead}
