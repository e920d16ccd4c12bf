name: 'my task!'
robot: panda
steps:
  - move: ready
