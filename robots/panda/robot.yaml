# yaml-language-server: $schema=../../schema/robot.schema.json
# Franka Emika Panda from example-robot-data, with the Franka datasheet limits.
name: panda
description: Franka Emika Panda, 7-DoF arm with a parallel gripper (example-robot-data URDF and SRDF)
urdf: package://example-robot-data/robots/panda_description/urdf/panda.urdf
srdf: package://example-robot-data/robots/panda_description/srdf/panda.srdf
base_link: panda_link0
arm_group: arm
home: ready
# the group names of MoveIt's panda_moveit_config, so that its files paste as they are
group_aliases: {panda_arm: arm, panda_arm_hand: arm_and_hand}
tcp:
  link: panda_hand_tcp
  approach_axis: [0.0, 0.0, 1.0]
  closing_axis: [0.0, 1.0, 0.0]
  # approach axis down (world -z), fingers closing along world y
  top_down: {xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
gripper:
  group: hand
  joints: [panda_finger_joint1]
  # each finger moves by q, so the gap is 2 q
  width: {joint: panda_finger_joint1, table: [[0.0, 0.0], [0.04, 0.08]]}
  open_state: open
  closed_state: close
  max_effort: 70.0
  finger_links: [panda_leftfinger, panda_rightfinger, panda_hand]
named_states:
  home:
    group: arm
    joints: {panda_joint1: 0.0, panda_joint2: -0.785398, panda_joint3: 0.0, panda_joint4: -2.356194,
             panda_joint5: 0.0, panda_joint6: 1.570796, panda_joint7: 0.785398}
  ready:
    group: arm
    joints: {panda_joint1: 0.0, panda_joint2: -0.3, panda_joint3: 0.0, panda_joint4: -2.2,
             panda_joint5: 0.0, panda_joint6: 1.9, panda_joint7: 0.785398}
  open:
    group: hand
    joints: {panda_finger_joint1: 0.04}
  close:
    group: hand
    joints: {panda_finger_joint1: 0.0}
joint_limits:
  panda_joint1: {max_velocity: 2.175, max_acceleration: 15.0, max_jerk: 7500.0}
  panda_joint2: {max_velocity: 2.175, max_acceleration: 7.5, max_jerk: 3750.0}
  panda_joint3: {max_velocity: 2.175, max_acceleration: 10.0, max_jerk: 5000.0}
  panda_joint4: {max_velocity: 2.175, max_acceleration: 12.5, max_jerk: 6250.0}
  panda_joint5: {max_velocity: 2.61, max_acceleration: 15.0, max_jerk: 7500.0}
  panda_joint6: {max_velocity: 2.61, max_acceleration: 20.0, max_jerk: 10000.0}
  panda_joint7: {max_velocity: 2.61, max_acceleration: 20.0, max_jerk: 10000.0}
  panda_finger_joint1: {max_velocity: 0.2, max_acceleration: 1.0}
planning:
  planning_pipelines: {pipeline_names: [ompl, pilz]}
  ompl:
    planning_plugins: [ompl_interface/OMPLPlanner]
    request_adapters:
      - default_planning_request_adapters/CheckStartStateBounds
      - default_planning_request_adapters/CheckStartStateCollision
    response_adapters:
      - default_planning_response_adapters/AddTimeOptimalParameterization
      - default_planning_response_adapters/ValidateSolution
  planner_configs:
    RRTConnect: {type: geometric::RRTConnect, range: 1.0}
    CompiledRRTConnect: {type: manipctl::CompiledRRTConnect, range: 1.0}
    RRTstar: {type: geometric::RRTstar, range: 0.0, goal_bias: 0.05}
    PRM: {type: geometric::PRM, max_nearest_neighbors: 10}
  arm:
    planner_configs: [RRTConnect, CompiledRRTConnect, RRTstar, PRM]
    default_planner_config: RRTConnect
    longest_valid_segment_fraction: 0.005
  kinematics:
    arm:
      kinematics_solver: trac_ik_kinematics_plugin/TRAC_IKKinematicsPlugin
      kinematics_solver_timeout: 0.05
      kinematics_solver_attempts: 3
  plan_request_params:
    planning_attempts: 1
    planning_pipeline: ompl
    planning_time: 5.0
    max_velocity_scaling_factor: 0.5
    max_acceleration_scaling_factor: 0.5
simulation:
  timestep: 0.002
  actuators:
    panda_joint1: {kp: 4500.0, kv: 450.0, force_limit: 87.0, armature: 0.1}
    panda_joint2: {kp: 4500.0, kv: 450.0, force_limit: 87.0, armature: 0.1}
    panda_joint3: {kp: 3500.0, kv: 350.0, force_limit: 87.0, armature: 0.1}
    panda_joint4: {kp: 3500.0, kv: 350.0, force_limit: 87.0, armature: 0.1}
    panda_joint5: {kp: 2000.0, kv: 200.0, force_limit: 12.0, armature: 0.1}
    panda_joint6: {kp: 2000.0, kv: 200.0, force_limit: 12.0, armature: 0.1}
    panda_joint7: {kp: 2000.0, kv: 200.0, force_limit: 12.0, armature: 0.1}
    panda_finger_joint1: {kp: 2000.0, kv: 100.0, force_limit: 70.0}
  gravity_compensation: true
  impratio: 10.0
  cone: elliptic
collision_padding: 0.0
