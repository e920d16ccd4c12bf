# yaml-language-server: $schema=../schema/task.schema.json
# A joint-space goal given as a list of joint values in group order (seed 000's `home_angles`), then a named pose.
name: joint_goal
description: Panda to a joint goal given as a list in group order, then back to a named pose
robot: panda
world: tabletop
seed: 0
steps:
  - name: to_joint_goal
    move:
      joints: [0.0, -0.5, 0.0, -2.0, 0.0, 1.57, 0.785]
  - name: home
    move: {named: home}
success:
  - {robot_at: home}
