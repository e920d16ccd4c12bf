# yaml-language-server: $schema=../../schema/robot.schema.json
# SO-101 from example-robot-data, with our SRDF (so101.srdf) and primitive jaw pads (NOTES.md says how they
# were measured). A 5-DoF arm: reach a pose with one free rotation (the approach axis) or the position only.
name: so101
description: SO-101, a 5-DoF low-cost arm with a one-servo gripper (example-robot-data URDF, our SRDF)
urdf: package://example-robot-data/robots/so_arm_description/urdf/so101.urdf
srdf: so101.srdf
base_link: base_link
arm_group: arm
home: home
tcp:
  link: gripper_frame_link
  approach_axis: [0.0, 0.0, 1.0]
  # from the TCP (on the fixed jaw's inner face) towards the moving jaw
  closing_axis: [-1.0, 0.0, 0.0]
  # approach axis down; R = diag(-1, 1, -1) keeps wrist_roll inside its limits
  top_down: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 3.141592653589793, 0.0]}
gripper:
  group: gripper
  joints: [gripper]
  jaw_center: fixed_jaw
  # jaw gap between the pads (coal distance), NOTES.md
  width:
    joint: gripper
    table: [[-0.174, 0.0018], [0.0, 0.0158], [0.1, 0.0221], [0.2, 0.0285], [0.3, 0.0348], [0.45, 0.0443],
            [0.6, 0.0534], [0.8, 0.0652], [1.0, 0.0764], [1.25, 0.0893], [1.5, 0.1007], [1.745, 0.1105]]
  open_state: gripper_open
  closed_state: gripper_close
  max_effort: 2.5
  finger_links: [gripper_link, moving_jaw_so101_v1_link]
joint_limits:
  # the URDF's velocity and effort limits are placeholders (10); an STS3215 servo turns ~4.7 rad/s unloaded
  shoulder_pan: {max_velocity: 3.0, max_acceleration: 10.0, max_effort: 3.0}
  shoulder_lift: {max_velocity: 3.0, max_acceleration: 10.0, max_effort: 3.0}
  elbow_flex: {max_velocity: 3.0, max_acceleration: 10.0, max_effort: 3.0}
  wrist_flex: {max_velocity: 3.0, max_acceleration: 10.0, max_effort: 3.0}
  wrist_roll: {max_velocity: 3.0, max_acceleration: 10.0, max_effort: 3.0}
  gripper: {max_velocity: 3.0, max_acceleration: 10.0, max_effort: 2.5}
planning:
  planning_pipelines: {pipeline_names: [ompl]}
  ompl:
    planning_plugins: [ompl_interface/OMPLPlanner]
    request_adapters:
      - default_planning_request_adapters/ResolveConstraintFrames
      - default_planning_request_adapters/ValidateWorkspaceBounds
      - default_planning_request_adapters/CheckStartStateBounds
      - default_planning_request_adapters/CheckStartStateCollision
    response_adapters:
      - default_planning_response_adapters/AddTimeOptimalParameterization
      - default_planning_response_adapters/ValidateSolution
  planner_configs:
    RRTConnect: {type: geometric::RRTConnect, range: 0.0}
  arm:
    planner_configs: [RRTConnect]
    default_planner_config: RRTConnect
    longest_valid_segment_fraction: 0.005
  kinematics:
    arm:
      kinematics_solver: trac_ik_kinematics_plugin/TRAC_IKKinematicsPlugin
      kinematics_solver_timeout: 0.2
      kinematics_solver_attempts: 3
  plan_request_params:
    planning_attempts: 10
    planning_pipeline: ompl
    planning_time: 5.0
    max_velocity_scaling_factor: 0.5
    max_acceleration_scaling_factor: 0.5
simulation:
  timestep: 0.002
  actuators:
    shoulder_pan: {kp: 60.0, kv: 3.0, force_limit: 3.0, armature: 0.005}
    shoulder_lift: {kp: 60.0, kv: 3.0, force_limit: 3.0, armature: 0.005}
    elbow_flex: {kp: 60.0, kv: 3.0, force_limit: 3.0, armature: 0.005}
    wrist_flex: {kp: 40.0, kv: 2.0, force_limit: 3.0, armature: 0.005}
    wrist_roll: {kp: 40.0, kv: 2.0, force_limit: 3.0, armature: 0.005}
    gripper: {kp: 20.0, kv: 1.0, force_limit: 2.5, armature: 0.005}
  gravity_compensation: true
  impratio: 10.0
  cone: elliptic
  finger_friction: [1.5, 0.01, 0.0001]
collision_overrides:
  gripper_link:
    primitives:
      - {shape: box, size: [0.005, 0.010, 0.0184], pose: {xyz: [-0.0104, -0.0002, -0.0952]}}
    no_object_contact: [wrist_roll_follower_so101_v1.stl]
  moving_jaw_so101_v1_link:
    primitives:
      - {shape: box, size: [0.005, 0.0194, 0.010], pose: {xyz: [-0.0098, -0.0723, 0.0189]}}
collision_padding: 0.0
