name: first
robot: panda
name: second
steps:
  - move: ready
