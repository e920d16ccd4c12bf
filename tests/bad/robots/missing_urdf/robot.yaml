name: bad_robot
urdf: urdf/nowhere.urdf
srdf: package://example-robot-data/robots/panda_description/srdf/panda.srdf
base_link: panda_link0
arm_group: arm
home: default
tcp: {link: panda_hand_tcp}
