# Setpoint for one joint module, interpreted according to its working mode.
std_msgs/Header header
float64 setpoint            # POSITION: rad; TORQUE: N*m; ignored in PASSIVE and OFF
float64 feedforward_torque  # N*m added in TORQUE and PASSIVE (e.g. gravity from the supervisor)
