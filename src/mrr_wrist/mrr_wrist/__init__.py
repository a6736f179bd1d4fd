"""DAUJ spherical wrist: kinematics, torque mapping (thesis ch. 4) and the wrist node."""
