# The whole MRR graph for `./mrr bringup` (mrr_bringup.bringup): the sim, the six joint drivers
# (one container process), the wrist node, the supervisor and the recorder. Params files are
# relative to this file (installed: share/mrr_bringup/config/). The drivers, the wrist node and
# the supervisor follow the sim's /clock; the recorder stamps messages with their publishers'
# send time on the system clock, as `ros2 bag record` does by default.
# A user with full ROS runs the same with `ros2 run <package> <executable> --ros-args
# -r __node:=<name> -r __ns:=<namespace> --params-file <file> -p use_sim_time:=true`.
# Control rate: the drivers (joint_drivers.yaml), the wrist and the supervisor run at 250 Hz, the
# modules' firmware and the physics at 1 kHz. On a 2-core host this graph takes about 154 % of
# the two cores idle at the door and more during a task; the supervisor and the wrist node run
# under SCHED_FIFO (realtime_priority) so that they wake on every /clock tick: 246-250 Hz in the
# README's sweep. 125 Hz here halves the drivers' share.
processes:
  - name: sim
    package: mrr_sim
    executable: sim
    params_files: [sim.yaml]
    nice: -10          # the stand-in hardware: its firmware and physics must keep real time
    # no realtime_priority: SCHED_FIFO for the sim and the drivers as well starved the
    # drivers (watchdog aborts in 12 of the first 15 sweep runs; README, 'Control rate')
  # The six joint drivers in one process (composition, mrr_joint_driver.driver_container): still
  # one node /mrr/<module> each, with the standalone driver's topics, services and parameters
  # (same params file), but one CAN socket, one receive thread and one 250 Hz control thread on
  # this 2-core host. One process per module instead: six entries with executable joint_driver,
  # name <module>.
  - name: joint_drivers
    package: mrr_joint_driver
    executable: joint_driver_container
    namespace: /mrr
    nice: -8
    params_files: [joint_drivers.yaml]
    parameters:
      use_sim_time: true
      modules: [waist, shoulder, elbow, wrist_m1, wrist_m3, gripper_roll]
  - name: wrist
    package: mrr_wrist
    executable: wrist
    namespace: /mrr
    nice: -5
    realtime_priority: 57   # SCHED_FIFO (root; refused: a warning, normal priority)
    params_files: [wrist.yaml]
    parameters: {use_sim_time: true, state_timeout: 0.5, rate: 250.0, motor_passive_strategy: torque_loop}
  - name: supervisor
    package: mrr_supervisor
    executable: supervisor
    namespace: /mrr
    nice: -5
    realtime_priority: 58   # SCHED_FIFO: wakes on every /clock tick (README, 'Control rate')
    params_files: [supervisor.yaml]
    parameters: {use_sim_time: true, control_rate: 250.0}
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
