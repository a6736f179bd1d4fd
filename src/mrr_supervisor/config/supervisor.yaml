# Parameters of the supervisor node /mrr/supervisor (mrr_supervisor.supervisor_node).
# The same file for every run of the sweep: nothing here knows the door (radius, pivot, friction).
/mrr/supervisor:
  ros__parameters:
    assembly: thesis_arm            # robot description (mrr_description), the one the sim loads
    control_rate: 250.0             # Hz
    driver_namespace: /mrr          # joint drivers /mrr/<module>
    wrist_node: /mrr/wrist          # the DAUJ joints wrist_yaw, wrist_pitch
    grasp_service: /sim/grasp       # stands in for the gripper
    release_service: /sim/release
    cart_velocity_topic: /sim/cart_velocity  # stands in for the mobile base's drive
    cart_yaw_rate: 0.2              # rad/s
    cart_acceleration: 0.25         # m/s^2, the cart's speed ramps (0: steps)
    cart_yaw_acceleration: 0.5      # rad/s^2, its turn-rate ramps
    feedback_rate: 10.0             # Hz, and at once on a stage or joint mode change
    task:
      pre_grasp_standoff: 0.05      # m, back from the knob along the gripper axis
      approach_speed_fraction: 0.3  # of the URDF velocity limits
      grasp_tolerance: 0.01         # m
      settle_timeout: 3.0           # s
      grasp_stiffness: 150.0        # N*m/rad: the gripper closes on an arm in TORQUE, gravity +
      grasp_damping: 10.0           #   this joint impedance about the grasp pose (0: POSITION)
      grasp_settle_time: 0.2        # s in TORQUE before the gripper closes
      force_ramp_time: 0.5          # s
      pull_speed: 0.05              # m/s: force strategy pulls with the least force up to the
                                    # goal's that keeps the knob moving this fast (0: constant)
      pull_speed_ki: 300.0          # N/(m/s)/s, its integral gain
      pull_speed_kp: 160.0          # N/(m/s), its proportional gain
      damping_time_constant: 0.5    # s: D_ii = M_ii(q_grasp) / 0.5 s (force_control.py)
      torque_limit_fraction: 1.0    # of each module's rated torque
      reposition_angle_deg: 12.0    # thesis 5.3.1 says 15..20 deg; here the wrist yaw (+-30 deg)
                                    # turns by about twice the door angle, so 12
      limit_margin_deg: 5.0         # or when a joint comes this close to a limit
      reposition_min_remaining_deg: 5.0
      multimode_joint_speed: 0.05   # rad/s, the ACTIVE joint
      position_door_rate_deg: 3.0   # deg/s, position baseline
      hinge_side: -1                # position baseline only (the thesis door, App. B)
      opening_sign: 0               # 0: latch the opening sense from the motion
      cart_speed: 0.1               # m/s
      adaptive_gain: 4000.0         # s/m^2: adaptive strategy, its tangent estimate turns toward
                                    # the tool's velocity v at gamma |v|^2 (0.1 s at 5 cm/s)
      adaptive_radial_gain: 5.0     # 1/s: its radial force loop (integral) to zero radial force
      ceiling_time: 2.0             # s: force strategy at the goal's whole pull_force this long
                                    # with the knob still (< 5 mm/s) aborts, naming the ceiling
      stale_timeout: 0.75           # s: a ROS-side gap this long aborts. The drivers and the
                                    # modules watch their own links: by default a module is lost
                                    # after 3 cycles + 35 ms and its watchdog trips at 50 ms, so
                                    # this is a last resort for a state that stopped changing
      mode_switch_timeout: 1.0      # s
      service_timeout: 5.0          # s
      cart_timeout: 30.0            # s
      stall_timeout: 15.0           # s
      stall_angle_deg: 0.5
      max_duration: 240.0           # s
