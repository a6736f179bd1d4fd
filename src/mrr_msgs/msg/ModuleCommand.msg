# Setpoint for one joint module, interpreted according to its working mode.
# header.stamp orders the command against mode switches: stamp it with the node clock (sim time
# under use_sim_time), as the stack's commanders do. A command stamped at or before the moment
# the driver accepted its last ~/set_mode was meant for the mode before it (a torque read as a
# position, or the reverse): it is dropped, counted in /diagnostics (commands_stale_after_switch)
# and logged at WARN once per switch. A zero stamp (an unstamped command, e.g. a simple script)
# is taken as before, but nothing protects it against a switch: counted (commands_unstamped)
# and reported once. src/mrr_protocol/PROTOCOL.md, "~/command and mode switches".
std_msgs/Header header
float64 setpoint            # POSITION: rad; TORQUE: N*m; ignored in PASSIVE and OFF
float64 feedforward_torque  # N*m added in TORQUE and PASSIVE (e.g. gravity from the supervisor)
