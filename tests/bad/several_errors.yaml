name: bad_case
robot: panda
world: tabletop
steps:
  - move: readdy
  - approach: {object: tabel}
  - gripper: half_open
