name: bad_case
robot: pandaa
steps:
  - move: ready
