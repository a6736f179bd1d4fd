# Joint drivers of the six arm modules (one node each, namespace /mrr). Use with:
#   ros2 run mrr_joint_driver joint_driver --ros-args -r __ns:=/mrr -r __node:=shoulder \
#     --params-file src/mrr_joint_driver/config/arm_modules.yaml
# Units SI (rad, N*m, s, Hz). Ratings: waist and shoulder are the thesis's large 150 N*m module
# (2.2.2); the others are the compact MRR2 class at 40 N*m (see mrr_joint_driver/modules.py for
# the load estimate behind it). Limits from thesis 6.2. Bus: the emulator's udp_multicast group
# on this host; see socketcan_vcan0.yaml to point every driver at vcan0 or a real can0.
# Timeouts and the fault policy are not set here: the driver's defaults apply (module lost
# within 3 cycles + 20 ms, module watchdog 50 ms, hold 0.5 s then brake; PROTOCOL.md). The
# control thread runs under SCHED_FIFO 60, below module_sim's 70 and above the demo graph's
# supervisor (58): at normal priority, higher-priority processes on a loaded 2-core host held
# a driver off for 357 ms and its module's watchdog tripped (issue 19).

/mrr/waist:
  ros__parameters:
    module: waist
    node_id: 1
    module_type: large
    rated_torque: 150.0
    position_min: -3.141592654
    position_max: 3.141592654
    control_rate: 250.0
    realtime_priority: 60        # SCHED_FIFO of the control thread (root or CAP_SYS_NICE; refused: normal, warned)
    request_timeout: 0.5
    passive_strategy: model
    latency_window: 5000
    friction_file: ""            # "" = built-in nominal model of the module class
    can:
      interface: udp_multicast
      channel: 239.74.163.2
      port: 0                    # 0: python-can's default 43113
      bitrate: 1000000
      extra_args: "{}"

/mrr/shoulder:
  ros__parameters:
    module: shoulder
    node_id: 2
    module_type: large
    rated_torque: 150.0
    position_min: -2.094395102
    position_max: 2.094395102
    control_rate: 250.0
    realtime_priority: 60        # SCHED_FIFO of the control thread (root or CAP_SYS_NICE; refused: normal, warned)
    request_timeout: 0.5
    passive_strategy: model
    latency_window: 5000
    friction_file: ""            # "" = built-in nominal model of the module class
    can:
      interface: udp_multicast
      channel: 239.74.163.2
      port: 0                    # 0: python-can's default 43113
      bitrate: 1000000
      extra_args: "{}"

/mrr/elbow:
  ros__parameters:
    module: elbow
    node_id: 3
    module_type: mrr2
    rated_torque: 40.0
    position_min: -2.094395102
    position_max: 2.094395102
    control_rate: 250.0
    realtime_priority: 60        # SCHED_FIFO of the control thread (root or CAP_SYS_NICE; refused: normal, warned)
    request_timeout: 0.5
    passive_strategy: model
    latency_window: 5000
    friction_file: ""            # "" = built-in nominal model of the module class
    can:
      interface: udp_multicast
      channel: 239.74.163.2
      port: 0                    # 0: python-can's default 43113
      bitrate: 1000000
      extra_args: "{}"

/mrr/wrist_m1:
  ros__parameters:
    module: wrist_m1
    node_id: 4
    module_type: mrr2
    rated_torque: 40.0
    position_min: -3.141592654
    position_max: 3.141592654
    control_rate: 250.0
    realtime_priority: 60        # SCHED_FIFO of the control thread (root or CAP_SYS_NICE; refused: normal, warned)
    request_timeout: 0.5
    passive_strategy: model
    latency_window: 5000
    friction_file: ""            # "" = built-in nominal model of the module class
    can:
      interface: udp_multicast
      channel: 239.74.163.2
      port: 0                    # 0: python-can's default 43113
      bitrate: 1000000
      extra_args: "{}"

/mrr/wrist_m3:
  ros__parameters:
    module: wrist_m3
    node_id: 5
    module_type: mrr2
    rated_torque: 40.0
    position_min: -3.141592654
    position_max: 3.141592654
    control_rate: 250.0
    realtime_priority: 60        # SCHED_FIFO of the control thread (root or CAP_SYS_NICE; refused: normal, warned)
    request_timeout: 0.5
    passive_strategy: model
    latency_window: 5000
    friction_file: ""            # "" = built-in nominal model of the module class
    can:
      interface: udp_multicast
      channel: 239.74.163.2
      port: 0                    # 0: python-can's default 43113
      bitrate: 1000000
      extra_args: "{}"

/mrr/gripper_roll:
  ros__parameters:
    module: gripper_roll
    node_id: 6
    module_type: mrr2
    rated_torque: 40.0
    position_min: -3.141592654
    position_max: 3.141592654
    control_rate: 250.0
    realtime_priority: 60        # SCHED_FIFO of the control thread (root or CAP_SYS_NICE; refused: normal, warned)
    request_timeout: 0.5
    passive_strategy: model
    latency_window: 5000
    friction_file: ""            # "" = built-in nominal model of the module class
    can:
      interface: udp_multicast
      channel: 239.74.163.2
      port: 0                    # 0: python-can's default 43113
      bitrate: 1000000
      extra_args: "{}"
