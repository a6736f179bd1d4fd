# The thesis arm of thesis_arm.yaml with the thesis's own wrist model in place of the DAUJ: a
# rigid spherical wrist (3.4, 5.4) whose yaw and pitch are each turned by an MRR2 module over
# +-120 deg. Thesis 5.4.2 studies the initial placement (waist start 0, +-30 deg) on this model;
# on the DAUJ (+-30 deg of yaw, 6.2) the tool cannot face the door from +-30 deg. Same geometry,
# masses and CAN node ids as thesis_arm; the wrist modules are /mrr/wrist_yaw and /mrr/wrist_pitch.
name: thesis_arm_spherical
description: 6-DoF elbow arm with a rigid spherical wrist (thesis 3.4, 5.4) and gripper roll on the L-LMA cart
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
  - type: spherical_wrist
    name: wrist
    yaw: {name: wrist_yaw, axis: [0, 0, 1], can_node_id: 4}
    pitch: {name: wrist_pitch, axis: [-1, 0, 0], can_node_id: 5}
  - type: gripper_roll
    name: gripper_roll
    can_node_id: 6
    axis: [0, 1, 0]
