# The whole MRR graph for `./mrr bringup` (mrr_bringup.bringup): the sim, the six joint drivers
# (one container process), the wrist node, the supervisor and the recorder. Each node reads the
# one params file of its own package (`$(find-pkg-share <package>)/config/...`); the robot is
# the `assembly` description. The drivers, the wrist node and the supervisor follow the sim's
# /clock; the recorder stamps messages with their publishers' send time on the system clock, as
# `ros2 bag record` does by default.
# A user with full ROS runs the same with `ros2 run <package> <executable> --ros-args
# -r __node:=<name> -r __ns:=<namespace> --params-file <file> -p use_sim_time:=true`.
# Control rate: the drivers, the wrist and the supervisor run at 250 Hz (their params files),
# the modules' firmware and the physics at 1 kHz. On a 2-core host this graph takes about 154 %
# of the two cores idle at the door and more during a task; the supervisor and the wrist node
# run under SCHED_FIFO (realtime_priority) so that they wake on every /clock tick.
# `parameters:` below holds only what this graph sets differently from the params files, each
# with its reason.
processes:
  - name: sim
    package: mrr_sim
    executable: sim
    params_files: [$(find-pkg-share mrr_sim)/config/sim.yaml]
    nice: -10          # the stand-in hardware: its firmware and physics must keep real time
    # no realtime_priority: SCHED_FIFO for the sim and the drivers as well starved the drivers
    # (watchdog aborts in 12 of the first 15 sweep runs; doc/performance.md, 'Control rate')
  # The six joint drivers in one process (composition, mrr_joint_driver.driver_container): still
  # one node /mrr/<module> each, with the standalone driver's topics, services and parameters
  # (same params file), but one CAN socket, one receive thread and one 250 Hz control thread on
  # this 2-core host. The modules hosted are the assembly's CAN modules.
  - name: joint_drivers
    package: mrr_joint_driver
    executable: joint_driver_container
    namespace: /mrr
    nice: -8
    params_files: [$(find-pkg-share mrr_joint_driver)/config/arm_modules.yaml]
    parameters:
      use_sim_time: true
      # The module's torque loop runs TORQUE and PASSIVE (no friction model needed).
      passive_strategy: torque_loop
      torque_loop: true
      # Exceptions to the driver's timeouts (module lost in 3 cycles + 20 ms, module watchdog
      # 50 ms) until the force loop runs in one process: this graph's driver cycle stalls for
      # 100-350 ms now and then, and the sim answers 40-80 ms late (doc/performance.md).
      module_timeout: 0.5
      module_watchdog_timeout: 0.5
      realtime_priority: 0    # SCHED_FIFO off: at 50 the demo's watchdogs tripped sooner on 2 cores
  - name: wrist
    package: mrr_wrist
    executable: wrist
    namespace: /mrr
    nice: -5
    realtime_priority: 57   # SCHED_FIFO (root; refused: a warning, normal priority)
    params_files: [$(find-pkg-share mrr_wrist)/config/wrist.yaml]
    # state_timeout: the drivers' stalls above (its params file: 0.1 s)
    parameters: {use_sim_time: true, state_timeout: 0.5}
  - name: supervisor
    package: mrr_supervisor
    executable: supervisor
    namespace: /mrr
    nice: -5
    realtime_priority: 58   # SCHED_FIFO: wakes on every /clock tick (doc/performance.md)
    params_files: [$(find-pkg-share mrr_supervisor)/config/supervisor.yaml]
    parameters: {use_sim_time: true}
  - name: recorder
    package: mrr_bringup
    executable: recorder
    nice: 5            # evaluation only: it yields to the control processes
    params_files: [recorder.yaml]
    parameters: {use_sim_time: false}   # stamps: the publishers' send time, as ros2 bag record does
  # /robot_description (latched), as robot_state_publisher offers it (mrr_bringup.description_node)
  - name: robot_description
    package: mrr_bringup
    executable: robot_description
    nice: 5
    parameters: {assembly: thesis_arm}
