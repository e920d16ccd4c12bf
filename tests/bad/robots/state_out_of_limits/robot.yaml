name: bad_robot
urdf: package://example-robot-data/robots/panda_description/urdf/panda.urdf
srdf: package://example-robot-data/robots/panda_description/srdf/panda.srdf
base_link: panda_link0
arm_group: arm
home: default
tcp: {link: panda_hand_tcp}
named_states:
  bent:
    group: arm
    joints: {panda_joint4: 0.5}
