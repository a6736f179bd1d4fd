# State of the DAUJ wrist seen as two joints, published by the wrist node at its cycle rate.
# Index 0 is wrist_yaw, index 1 wrist_pitch (names in joint_names). Units are SI (REP 103).
# Mode, status and fault numbers are the MODE_*, STATUS_* and FAULT_* of mrr_msgs/ModuleState.
std_msgs/Header header
string[2] joint_names        # "wrist_yaw", "wrist_pitch"
uint8 mode                   # working mode of the wrist: both motors' mode; MODE_FAULT if either is
float64[2] position          # rad, from the motor angles through thesis (4-11)..(4-15)
float64[2] velocity          # rad/s, J2 J1 (4-19), (4-26) times the motor rates
float64[2] torque            # N*m, ESTIMATED from the motor torques through (4-30): no torque sensor
bool torque_reliable         # false near the straight-wrist singularity, where `torque` is not usable
float64 condition_number     # of the motor-to-joint Jacobian J2 J1 (grows as the wrist straightens)
float64[2] setpoint          # active setpoint: rad in POSITION, N*m in TORQUE
float64[2] torque_command    # joint torque commanded, N*m (TORQUE: setpoint + feedforward; else feedforward), sent to the motors through (4-28)
uint16 status                # STATUS_* bits of either motor (OR)
uint8 fault_code             # FAULT_* of the first faulted motor, FAULT_NONE when healthy
string fault_message         # human-readable reason, empty when healthy
string passive_strategy      # "model" when mode == MODE_PASSIVE (the wrist has no torque sensor)
mrr_msgs/ModuleState[2] motors  # latest states of the motor modules wrist_m1, wrist_m3
