name: bad_case
robot: panda
world: tabletop
planning:
  kinematics:
    arm: {kinematics_solver: kdl}
steps:
  - move: ready
