# The two wrist modules of the spherical-wrist variant (urdf/assemblies/thesis_arm_spherical.yaml,
# graph_spherical.yaml), on top of joint_drivers.yaml: yaw and pitch each an MRR2 module over
# +-120 deg, at the CAN node ids of the DAUJ motors they replace.
/mrr/wrist_yaw:
  ros__parameters:
    node_id: 4
    module_type: mrr2
    rated_torque: 40.0
    position_min: -2.0943951023931953
    position_max: 2.0943951023931953
    control_rate: 250.0          # Hz, as the wrist node and the supervisor (graph.yaml)
    realtime_priority: 0         # SCHED_FIFO off: at 50 the demo's watchdogs tripped sooner on 2 cores
    module_timeout: 0.5          # s: exception to the defaults (joint_drivers.yaml)
    module_watchdog_timeout: 0.5 # s: exception to the defaults (joint_drivers.yaml)
    can.interface: udp_multicast
    can.channel: 239.74.163.2
    passive_strategy: torque_loop # PASSIVE on the module torque loop (no friction model)
    torque_loop: true            # TORQUE: the module tracks the command with its torque sensor
/mrr/wrist_pitch:
  ros__parameters:
    node_id: 5
    module_type: mrr2
    rated_torque: 40.0
    position_min: -2.0943951023931953
    position_max: 2.0943951023931953
    control_rate: 250.0          # Hz, as the wrist node and the supervisor (graph.yaml)
    realtime_priority: 0         # SCHED_FIFO off: at 50 the demo's watchdogs tripped sooner on 2 cores
    module_timeout: 0.5          # s: exception to the defaults (joint_drivers.yaml)
    module_watchdog_timeout: 0.5 # s: exception to the defaults (joint_drivers.yaml)
    can.interface: udp_multicast
    can.channel: 239.74.163.2
    passive_strategy: torque_loop # PASSIVE on the module torque loop (no friction model)
    torque_loop: true            # TORQUE: the module tracks the command with its torque sensor
