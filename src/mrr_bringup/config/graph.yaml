# The whole MRR graph for `./mrr bringup` (mrr_bringup.bringup): the sim, the arm controller
# (the six joint drivers, the wrist node and the supervisor in one process, one control loop),
# the recorder and the description. Each node reads the one params file of its own package
# (`$(find-pkg-share <package>)/config/...`); the robot is the `assembly` description. The arm
# controller's nodes follow the sim's /clock; the recorder stamps messages with their
# publishers' send time on the system clock, as `ros2 bag record` does by default.
# A user with full ROS runs the same with `ros2 run <package> <executable> --ros-args
# -r __node:=<name> -r __ns:=<namespace> --params-file <file> -p use_sim_time:=true`.
# Control rate: the arm controller's loop runs at 250 Hz (the drivers' params file), the modules'
# firmware and the physics at 1 kHz.
# `parameters:` below holds only what this graph sets differently from the params files, each
# with its reason.
processes:
  - name: sim
    package: mrr_sim
    executable: sim
    params_files: [$(find-pkg-share mrr_sim)/config/sim.yaml]
    nice: -10          # the stand-in hardware: its firmware and physics must keep real time
    # /clock at 50 Hz: the arm controller extrapolates between ticks on the monotonic clock
    # (its sim_clock_extrapolation, 0.05 s), so a faster clock only costs wakes
    # The stand-in firmware answers every 1 ms: its physics thread runs SCHED_FIFO above the
    # arm controller's loop (60), as module_sim does for the README's pair. At normal priority
    # its steps stalled 18-72 ms now and then (its stall warnings), and the controller
    # rightly declared all six modules lost.
    parameters: {clock_rate: 50.0, realtime_priority: 70}
  # One process, one 250 Hz loop: read the bus into every driver core, update (the DAUJ
  # mapping, the door task and its force law), write every module's frames in one burst
  # (mrr_arm_controller). It hosts /mrr/<module> for each of the assembly's CAN modules,
  # /mrr/wrist and /mrr/supervisor, with the standalone nodes' topics, services and parameters.
  - name: arm_controller
    package: mrr_arm_controller
    executable: arm_controller
    namespace: /mrr
    nice: -8
    params_files:
      - $(find-pkg-share mrr_joint_driver)/config/arm_modules.yaml
      - $(find-pkg-share mrr_wrist)/config/wrist.yaml
      - $(find-pkg-share mrr_supervisor)/config/supervisor.yaml
    parameters:
      use_sim_time: true
      # The module's torque loop runs TORQUE and PASSIVE (no friction model needed).
      passive_strategy: torque_loop
      torque_loop: true
      # The lean cycle: each module sends STATUS after every 4th STATE (and at once on any
      # flag, mode or fault change; PROTOCOL.md). Bus load 0.41 instead of 0.55 at 250 Hz,
      # and a third fewer frames for the loop to read (src/mrr_bringup/benchmarks/bench_graph.py).
      status_interval: 4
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
