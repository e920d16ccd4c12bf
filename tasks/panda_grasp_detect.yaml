# yaml-language-server: $schema=../schema/task.schema.json
# Seed 001's detect-then-pick flow without a learned model: a depth camera on the hand (its extrinsic given like a
# hand-eye calibration result: translation + quaternion in panda_hand), antipodal grasps detected on the point
# cloud in the camera frame, moved to the world through the frame tree, grasps below score 0.5 dropped; then open,
# pre-grasp 12 cm back along the approach axis, straight-line approach, close, lift 15 cm along world z.
# The detections are a snapshot: nothing updates them while the robot moves.
name: panda_grasp_detect
description: Panda detects grasps on a cube with a wrist depth camera and picks the best one (seed 001)
robot: panda
world: tabletop
seed: 0
planning:
  plan_request_params: {planning_attempts: 1, planning_time: 5.0, max_velocity_scaling_factor: 0.5}
frames:
  wrist_camera_optical:
    parent: panda_hand
    # easy_handeye-style result: the camera 6 cm beside the fingers, tilted 8.5 deg toward the grasp region
    transform: {xyz: [0.06, 0.0, 0.03], quat_xyzw: [0.0, -0.0741, 0.0, 0.99725]}
cameras:
  wrist:
    frame: wrist_camera_optical
    pose: {xyz: [0.0, 0.0, 0.0]}
    width: 640
    height: 480
    fovy: 58.0
    depth_noise: 0.0005
objects:
  cube:
    shape: box
    size: [0.04, 0.04, 0.04]
    pose: {xyz: [0.5, -0.2, 0.02], rpy: [0.0, 0.0, 0.4]}
    mass: 0.05
    friction: [1.0, 0.005, 0.0001]
    color: [0.85, 0.2, 0.2, 1.0]
steps:
  - move: {named: ready}
  - gripper: open
  - name: observe
    move: {pose: {xyz: [0.45, -0.2, 0.42], orientation: top_down}}
  - detect_grasps: {camera: wrist, score_threshold: 0.5, max_grasps: 10, store: grasps}
  - pick: {candidates: detected, detections: grasps, pre_grasp: 0.12, lift: 0.15}
success:
  - {object: cube, lifted: 0.12}
  - {object: cube, held: true}
