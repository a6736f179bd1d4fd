# Parameters shared by every joint driver /mrr/<module> (mrr_joint_driver.joint_driver_node).
# Use with:
#   ros2 run mrr_joint_driver joint_driver --ros-args -r __ns:=/mrr -r __node:=shoulder \
#     --params-file src/mrr_joint_driver/config/arm_modules.yaml
# The module itself is not described here: its node id, class, rating and limits come from the
# robot description (`assembly`, urdf/assemblies/<assembly>.yaml with urdf/modules/), looked up
# by the node's name. A new arm needs a new assembly file, not a new params file.
# Units SI (rad, N*m, s, Hz). Bus: the emulator's udp_multicast group on this host; load
# socketcan_vcan0.yaml after this file to point every driver at vcan0 or a real can0.
# Timeouts and the fault policy are not set here: the driver's defaults apply (module lost
# within 3 cycles + 35 ms, module watchdog 50 ms, hold 0.5 s then brake; PROTOCOL.md). The
# control thread runs under SCHED_FIFO 60, below module_sim's 70: at normal priority, other
# processes on a loaded 2-core host held a driver off for 357 ms and its module's watchdog
# tripped.
/**:
  ros__parameters:
    assembly: thesis_arm         # the robot description the module facts come from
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
