# yaml-language-server: $schema=../schema/sweep.schema.json
name: pick_cube
description: pick_cube with the cube moved +-1.5 cm and turned +-0.3 rad, its size, mass and friction varied.
task: ../tasks/pick_cube.yaml
trials: 20
seed: 0
randomize:
  objects:
    cube:
      x: [-0.015, 0.015]
      y: [-0.015, 0.015]
      yaw: [-0.3, 0.3]
      size_scale: [0.9, 1.1]
      mass: [0.02, 0.04]
      friction: [0.8, 1.2]
  task:
    max_velocity_scaling_factor: [0.4, 0.8]
