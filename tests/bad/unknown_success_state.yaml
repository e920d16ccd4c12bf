name: bad_case
robot: panda
world: tabletop
steps:
  - move: ready
success:
  - {robot_at: hom}
