name: bad_case
robot: 5
steps:
  - move: ready
