# The 6-DoF elbow manipulator with a DAUJ spherical wrist and a gripper roll on the L-LMA cart
# (thesis ch. 3, Fig. 3-5; ch. 5.3.2). Frame mrr_base is the spatial frame S of 5.3.2: on the
# waist axis at ground level. The zero pose is fully extended along +y; every joint axis and
# point is the one of (3-3) / (3-53) with L0 = 0.620 (0.170 cart + 0.450), L1 = L2 = 0.380 m.
# Modules are listed base to tip; each mounts where the previous one ends.
name: thesis_arm
description: 6-DoF elbow arm with DAUJ wrist and gripper roll on the L-LMA cart (thesis ch. 3, 5)
base_frame: mrr_base
modules:
  - type: lla_cart
    name: cart
  - type: mrr_large           # the base joints carry the whole arm: large modules
    name: waist
    can_node_id: 1
    axis: [0, 0, 1]
    tube: [0.0, 0.0, 0.450]   # column from the cart top to the shoulder axis (L0 - cart height)
    lower_deg: -180.0         # 360 deg of travel (6.2), centred on the zero pose; not continuous
    upper_deg: 180.0          # because the module has limit switches and cables (2.1)
    housing_mass: 1.5
  - type: mrr_large           # ~33 N*m gravity + ~29 N*m pull + ~36 N*m friction at most
    name: shoulder
    can_node_id: 2
    axis: [-1, 0, 0]
    tube: [0.0, 0.380, 0.0]   # L1; MRR2 link, 0.5 kg (5.4.1)
    housing_mass: 1.5         # the arm's joint mass of 5.4.1 (on the axis: no gravity torque)
  - type: mrr2
    name: elbow
    can_node_id: 3
    axis: [-1, 0, 0]
    tube: [0.0, 0.380, 0.0]   # L2; the wrist tube, 1.3 kg (5.4.1)
    tube_mass: 1.3
  - type: dauj_wrist
    name: wrist
    yaw: {name: wrist_yaw, axis: [0, 0, 1]}
    pitch: {name: wrist_pitch, axis: [-1, 0, 0]}
    motors:
      - {name: wrist_m1, can_node_id: 4}
      - {name: wrist_m3, can_node_id: 5}
  - type: gripper_roll
    name: gripper_roll
    can_node_id: 6
    axis: [0, 1, 0]
