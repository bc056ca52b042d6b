# No payload: the payload body stays on the robot with zero mass.
name: none
