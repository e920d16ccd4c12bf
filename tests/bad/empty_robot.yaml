name: bad_case
robot: ''
steps:
  - move: ready
