# Parameters of the wrist node /mrr/wrist (mrr_wrist.wrist_node).
/mrr/wrist:
  ros__parameters:
    phi: 0.4363323129985824          # 25 deg, mrr_wrist.dauj.DEFAULT_PHI (read-only)
    pitch_yaw_limit: 0.5235987755982988  # 30 deg (thesis 6.2, read-only)
    control_rate: 250.0              # Hz, as the drivers and the supervisor
    state_timeout: 0.1               # s
    service_timeout: 2.0             # s
    reliable_condition: 10.0         # condition number of J2 J1
    torque_source: torque_command    # or "torque"
    motor_passive_strategy: torque_loop  # PASSIVE motors on the module torque loop
    motor_nodes: ["/mrr/wrist_m1", "/mrr/wrist_m3"]
    motor_zero: [-1.5707963267948966, 1.5707963267948966]  # thesis (theta1, theta3) at module zero: straight wrist
