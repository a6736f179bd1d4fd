# State of one joint module as the host sees it, published by its driver at the cycle rate.
# Units are SI (REP 103): rad, rad/s, N*m, A.

# Working modes. The numbers are the ones on the wire (see mrr_protocol/mrr_module.dbc),
# except MODE_PASSIVE, which the driver runs on top of the module's TORQUE mode (thesis 2.2).
uint8 MODE_OFF=0
uint8 MODE_POSITION=1
uint8 MODE_TORQUE=2
uint8 MODE_PASSIVE=3
uint8 MODE_HOMING=4
uint8 MODE_FAULT=5

# Status flag bits (field `status`).
uint16 STATUS_BRAKE_ENGAGED=1
uint16 STATUS_HOMED=2
uint16 STATUS_LIMIT_POSITIVE=4
uint16 STATUS_LIMIT_NEGATIVE=8
uint16 STATUS_WATCHDOG_TRIPPED=16
uint16 STATUS_HOLDING=32
uint16 STATUS_SETPOINT_CLAMPED=64
uint16 STATUS_MODULE_LOST=128
uint16 STATUS_BUS_CONFLICT=256

# Fault codes (field `fault_code`), shared with the module firmware's emergency frame.
uint8 FAULT_NONE=0
uint8 FAULT_HOST_WATCHDOG=1
uint8 FAULT_HARD_LIMIT=2
uint8 FAULT_OVER_TORQUE=3
uint8 FAULT_ENCODER=4
uint8 FAULT_TORQUE_SENSOR=5
uint8 FAULT_OVER_TEMPERATURE=6
uint8 FAULT_MODULE_LOST=7
uint8 FAULT_BUS_ERROR=8
uint8 FAULT_INJECTED=9
uint8 FAULT_BUS_CONFLICT=10
uint8 FAULT_COMMAND_EXPIRED=11   # host-side: in TORQUE the commanding layer fell silent

std_msgs/Header header
string module            # module name, e.g. "shoulder"
uint8 mode               # working mode in effect (MODE_*)
uint8 firmware_mode      # mode the module firmware reports (PASSIVE shows as TORQUE here)
float64 position         # joint position, rad
float64 velocity         # joint velocity, rad/s
float64 torque           # measured output torque (harmonic-drive torque sensor), N*m
float64 motor_current    # motor current, A
float64 setpoint         # active setpoint: rad in POSITION, N*m in TORQUE
float64 torque_command   # total torque last sent to the module, N*m
uint16 status            # STATUS_* bits
uint8 fault_code         # FAULT_*
string fault_message     # human-readable reason, empty when healthy
string passive_strategy  # "trend", "model", "torque_feedback" or "torque_loop" when mode == MODE_PASSIVE
