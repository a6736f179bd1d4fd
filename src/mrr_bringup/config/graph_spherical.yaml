# The graph of graph.yaml for the spherical-wrist variant of the arm
# (urdf/assemblies/thesis_arm_spherical.yaml): the same sim, drivers, supervisor and recorder on
# the assembly whose wrist yaw and pitch are each an MRR2 module, and so no wrist node (its joints
# are served by their own drivers). Thesis 5.4.2's initial-placement study runs on it:
#   ./mrr exec -- python src/mrr_bringup/benchmarks/sweep.py --only placement \
#       --config src/mrr_bringup/config/graph_spherical.yaml -o results/placement_spherical
processes:
  - name: sim
    package: mrr_sim
    executable: sim
    params_files: [$(find-pkg-share mrr_sim)/config/sim.yaml]
    parameters: {assembly: thesis_arm_spherical, clock_rate: 50.0, realtime_priority: 70}  # as in graph.yaml
    nice: -10          # the stand-in hardware: its firmware and physics must keep real time
  # The six joint drivers in one process (composition, mrr_joint_driver.driver_container): still
  # one node /mrr/<module> each, with the standalone driver's topics, services and parameters
  # (same params file), but one CAN socket, one receive thread and one 250 Hz control thread on
  # this 2-core host. The modules hosted are the assembly's CAN modules.
  - name: arm_controller
    package: mrr_arm_controller
    executable: arm_controller
    namespace: /mrr
    nice: -8
    params_files:
      - $(find-pkg-share mrr_joint_driver)/config/arm_modules.yaml
      - $(find-pkg-share mrr_supervisor)/config/supervisor.yaml
    parameters:   # as in graph.yaml, on this assembly (no DAUJ wrist: no wrist node)
      use_sim_time: true
      assembly: thesis_arm_spherical
      passive_strategy: torque_loop
      torque_loop: true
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
    parameters: {assembly: thesis_arm_spherical}
