# Setpoint for the DAUJ wrist seen as two joints, interpreted according to the wrist's working
# mode, like mrr_msgs/ModuleCommand for one module. Index 0 is wrist_yaw, index 1 wrist_pitch
# (the URDF order; WristState.joint_names spells it). Units are SI (REP 103).
# header.stamp as in ModuleCommand: a command stamped at or before the wrist's last successful
# ~/set_mode is dropped and counted (commands_stale_after_switch); a zero stamp is taken as
# before, counted (commands_unstamped) and reported once.
std_msgs/Header header
float64[2] setpoint            # POSITION: rad; TORQUE: N*m; ignored in PASSIVE and OFF
float64[2] feedforward_torque  # N*m added in POSITION, TORQUE and PASSIVE (e.g. gravity)
