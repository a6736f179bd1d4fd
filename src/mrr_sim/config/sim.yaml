# Parameters of the PyBullet sim node /sim (mrr_sim.sim_node). The only place the door is known:
# the supervisor never sees these values (it does not subscribe to /sim/*).
/sim:
  ros__parameters:
    assembly: thesis_arm
    real_time_factor: 1.0        # paced to the wall clock; the other nodes use /clock
    pacing_max_lag: 1.0          # s: a stall up to this long is caught up, at most
    pacing_catch_up: 1.25        #   1.25x real time (no burst: the firmware watchdogs count sim
                                 #   time); a longer one is given up (sim time slips)
    realtime_priority: 0         # SCHED_FIFO for the physics/firmware thread; off, as the drivers
    truth_rate: 100.0            # Hz, /sim/door, /sim/cart_pose, /sim/joint_states
    grasp_tolerance: 0.02        # m
    grip_force: 150.0            # N, the gripper's hold (a pull beyond it slips)
    grasp_closing_time: 0.3      # s, the fingers close: the hold ramps up to grip_force
    grip_stiffness: 5000.0       # N/m, the fingers and pads (0: a rigid grasp constraint)
    grip_damping: 50.0           # N*s/m
    grip_rotational_stiffness: 200.0  # N*m/rad
    grip_rotational_damping: 0.1      # N*m*s/rad
    joint_friction: true         # truth friction in the drives (Tables 2-1, 6-1)
    can.interface: udp_multicast
    can.channel: 239.74.163.2
    can.extra_args: '{"hop_limit": 0}'   # TTL 0: frames never leave the host
    door.knob_radius: 0.8        # m, thesis 5.3.2
    door.knob_height: 1.01       # m
    door.friction_moment: 18.0   # N*m, M_f
    door.closer_stiffness: 0.0   # N*m/rad, a door closer's spring (0..25; issue 25)
    door.closer_preload: 0.0     # N*m, its moment at the closed position (0..10)
    door.hinge_side: left        # the hinge seen from the arm: left (the thesis door) or right
                                 # (mirrored, knob at -y; the cart at the reflected placement)
    # cart.x / cart.y / cart.yaw unset: the thesis's App. B placement in front of the knob
