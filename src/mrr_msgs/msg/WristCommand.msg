# Setpoint for the DAUJ wrist seen as two joints, interpreted according to the wrist's working
# mode, like mrr_msgs/ModuleCommand for one module. Index 0 is wrist_yaw, index 1 wrist_pitch
# (the URDF order; WristState.joint_names spells it). Units are SI (REP 103).
std_msgs/Header header
float64[2] setpoint            # POSITION: rad; TORQUE: N*m; ignored in PASSIVE and OFF
float64[2] feedforward_torque  # N*m added in POSITION, TORQUE and PASSIVE (e.g. gravity)
