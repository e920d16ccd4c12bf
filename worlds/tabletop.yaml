# yaml-language-server: $schema=../schema/world.schema.json
# A table whose top is the plane z = 0, with the robot's base standing on it at the origin.
name: tabletop
description: A 1.2 m x 1.2 m table, top at z = 0, robot base at the origin, an overhead depth camera
floor: false
objects:
  table:
    shape: box
    size: [1.2, 1.2, 0.04]
    pose: {xyz: [0.3, 0.0, -0.02]}
    static: true
    friction: 0.8
    color: [0.55, 0.42, 0.3, 1.0]
cameras:
  overhead:
    frame: world
    # optical frame: z forward (down onto the table), x right, y down in the image
    pose: {xyz: [0.35, 0.0, 0.75], rpy: [3.141592653589793, 0.0, -1.5707963267948966]}
    width: 640
    height: 480
    fovy: 58.0
lights:
  - {pos: [0.3, 0.0, 1.5], dir: [0.0, 0.0, -1.0], directional: true}
