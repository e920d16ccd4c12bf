name: bad_case
robot: panda
world: tabletop
objects:
  part: {shape: mesh, file: meshes/part.stl, pose: {xyz: [0.5, 0.0, 0.0]}}
steps:
  - move: ready
