# The whole MRR graph for `./mrr bringup` (mrr_bringup.bringup): the sim, six joint drivers, the
# wrist node, the supervisor and the recorder, each a process of its own. Params files are
# relative to this file (installed: share/mrr_bringup/config/). Everything but the sim follows
# the sim's /clock.
# A user with full ROS runs the same with `ros2 run <package> <executable> --ros-args
# -r __node:=<name> -r __ns:=<namespace> --params-file <file> -p use_sim_time:=true`.
processes:
  - name: sim
    package: mrr_sim
    executable: sim
    params_files: [sim.yaml]
  - name: waist
    package: mrr_joint_driver
    executable: joint_driver
    namespace: /mrr
    params_files: [joint_drivers.yaml]
    parameters: {use_sim_time: true}
  - name: shoulder
    package: mrr_joint_driver
    executable: joint_driver
    namespace: /mrr
    params_files: [joint_drivers.yaml]
    parameters: {use_sim_time: true}
  - name: elbow
    package: mrr_joint_driver
    executable: joint_driver
    namespace: /mrr
    params_files: [joint_drivers.yaml]
    parameters: {use_sim_time: true}
  - name: wrist_m1
    package: mrr_joint_driver
    executable: joint_driver
    namespace: /mrr
    params_files: [joint_drivers.yaml]
    parameters: {use_sim_time: true}
  - name: wrist_m3
    package: mrr_joint_driver
    executable: joint_driver
    namespace: /mrr
    params_files: [joint_drivers.yaml]
    parameters: {use_sim_time: true}
  - name: gripper_roll
    package: mrr_joint_driver
    executable: joint_driver
    namespace: /mrr
    params_files: [joint_drivers.yaml]
    parameters: {use_sim_time: true}
  - name: wrist
    package: mrr_wrist
    executable: wrist
    namespace: /mrr
    params_files: [wrist.yaml]
    parameters: {use_sim_time: true, state_timeout: 0.25}
  - name: supervisor
    package: mrr_supervisor
    executable: supervisor
    namespace: /mrr
    params_files: [supervisor.yaml]
    parameters: {use_sim_time: true}
  - name: recorder
    package: mrr_bringup
    executable: recorder
    params_files: [recorder.yaml]
    parameters: {use_sim_time: true}
