# Parameters of the six joint drivers /mrr/<module> (mrr_joint_driver.joint_driver_node).
# Node ids, module classes, ratings and limits are those of the description
# (urdf/assemblies/thesis_arm.yaml, urdf/modules/module_types.yaml); test_door_graph.py checks
# that they agree. Common settings are repeated per node (a params file has no inheritance).
# Timeouts: the driver's defaults (PROTOCOL.md, "Timeouts"), as in
# mrr_joint_driver/config/arm_modules.yaml, with one exception until the real-time controller
# issue lands: both watchdogs are 0.5 s, not 28 ms (host) and 50 ms (module). The graph's
# three-process loop still stalls: the driver container's control cycle for 100-350 ms now and
# then (README, "Not met yet"), and the sim, whose firmware answers the drivers, for 40-80 ms
# (with the defaults, all six drivers declared their modules lost 5 s into a `make demo` run).
/mrr/waist:
  ros__parameters:
    node_id: 1
    module_type: large
    rated_torque: 150.0
    position_min: -3.141592653589793
    position_max: 3.141592653589793
    control_rate: 250.0          # Hz, as the wrist node and the supervisor (graph.yaml)
    realtime_priority: 0         # SCHED_FIFO off: at 50 the demo's watchdogs tripped sooner on 2 cores
    module_timeout: 0.5          # s: exception to the defaults, see the header
    module_watchdog_timeout: 0.5 # s: exception to the defaults, see the header
    can.interface: udp_multicast
    can.channel: 239.74.163.2
    passive_strategy: torque_loop # PASSIVE on the module torque loop (no friction model)
    torque_loop: true            # TORQUE: the module tracks the command with its torque sensor
/mrr/shoulder:
  ros__parameters:
    node_id: 2
    module_type: large
    rated_torque: 150.0
    position_min: -2.0943951023931953
    position_max: 2.0943951023931953
    control_rate: 250.0          # Hz, as the wrist node and the supervisor (graph.yaml)
    realtime_priority: 0         # SCHED_FIFO off: at 50 the demo's watchdogs tripped sooner on 2 cores
    module_timeout: 0.5          # s: exception to the defaults, see the header
    module_watchdog_timeout: 0.5 # s: exception to the defaults, see the header
    can.interface: udp_multicast
    can.channel: 239.74.163.2
    passive_strategy: torque_loop # PASSIVE on the module torque loop (no friction model)
    torque_loop: true            # TORQUE: the module tracks the command with its torque sensor
/mrr/elbow:
  ros__parameters:
    node_id: 3
    module_type: mrr2
    rated_torque: 40.0
    position_min: -2.0943951023931953
    position_max: 2.0943951023931953
    control_rate: 250.0          # Hz, as the wrist node and the supervisor (graph.yaml)
    realtime_priority: 0         # SCHED_FIFO off: at 50 the demo's watchdogs tripped sooner on 2 cores
    module_timeout: 0.5          # s: exception to the defaults, see the header
    module_watchdog_timeout: 0.5 # s: exception to the defaults, see the header
    can.interface: udp_multicast
    can.channel: 239.74.163.2
    passive_strategy: torque_loop # PASSIVE on the module torque loop (no friction model)
    torque_loop: true            # TORQUE: the module tracks the command with its torque sensor
/mrr/wrist_m1:
  ros__parameters:
    node_id: 4
    module_type: mrr2
    rated_torque: 40.0
    position_min: -3.141592653589793
    position_max: 3.141592653589793
    control_rate: 250.0          # Hz, as the wrist node and the supervisor (graph.yaml)
    realtime_priority: 0         # SCHED_FIFO off: at 50 the demo's watchdogs tripped sooner on 2 cores
    module_timeout: 0.5          # s: exception to the defaults, see the header
    module_watchdog_timeout: 0.5 # s: exception to the defaults, see the header
    can.interface: udp_multicast
    can.channel: 239.74.163.2
    passive_strategy: torque_loop # PASSIVE on the module torque loop (no friction model)
    torque_loop: true            # TORQUE: the module tracks the command with its torque sensor
/mrr/wrist_m3:
  ros__parameters:
    node_id: 5
    module_type: mrr2
    rated_torque: 40.0
    position_min: -3.141592653589793
    position_max: 3.141592653589793
    control_rate: 250.0          # Hz, as the wrist node and the supervisor (graph.yaml)
    realtime_priority: 0         # SCHED_FIFO off: at 50 the demo's watchdogs tripped sooner on 2 cores
    module_timeout: 0.5          # s: exception to the defaults, see the header
    module_watchdog_timeout: 0.5 # s: exception to the defaults, see the header
    can.interface: udp_multicast
    can.channel: 239.74.163.2
    passive_strategy: torque_loop # PASSIVE on the module torque loop (no friction model)
    torque_loop: true            # TORQUE: the module tracks the command with its torque sensor
/mrr/gripper_roll:
  ros__parameters:
    node_id: 6
    module_type: mrr2
    rated_torque: 40.0
    position_min: -3.141592653589793
    position_max: 3.141592653589793
    control_rate: 250.0          # Hz, as the wrist node and the supervisor (graph.yaml)
    realtime_priority: 0         # SCHED_FIFO off: at 50 the demo's watchdogs tripped sooner on 2 cores
    module_timeout: 0.5          # s: exception to the defaults, see the header
    module_watchdog_timeout: 0.5 # s: exception to the defaults, see the header
    can.interface: udp_multicast
    can.channel: 239.74.163.2
    passive_strategy: torque_loop # PASSIVE on the module torque loop (no friction model)
    torque_loop: true            # TORQUE: the module tracks the command with its torque sensor
