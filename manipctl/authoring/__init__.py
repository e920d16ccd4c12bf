"""Writing robot.yaml files: `manipctl robot import` (a MoveIt config package) and `manipctl robot init`
(a bare URDF). Above robot/, sim/ and spec/: it builds the robot, gives it servos and validates it."""
