name: bad_case
robot: panda
world: tabletop
steps:
  - gripper: half_open
