# The arm of thesis_arm.yaml without its DAUJ wrist: four modules (waist, shoulder, elbow and the
# gripper roll), the gripper mounted straight on the elbow's link tube. A 4-DoF arm for a lab
# that builds the arm in stages; it has no wrist node (no DAUJ motors). Added as this one file:
# the URDF, the sim, the drivers (node ids, classes, limits) and `./mrr bringup --assembly`
# all take it from here.
name: thesis_arm_no_wrist
description: 4-DoF elbow arm with a gripper roll and no wrist, on the L-LMA cart (thesis ch. 3, 5)
base_frame: mrr_base
modules:
  - type: lla_cart
    name: cart
  - type: mrr_large
    name: waist
    can_node_id: 1
    axis: [0, 0, 1]
    tube: [0.0, 0.0, 0.450]
    lower_deg: -180.0
    upper_deg: 180.0
    housing_mass: 1.5
  - type: mrr_large
    name: shoulder
    can_node_id: 2
    axis: [-1, 0, 0]
    tube: [0.0, 0.380, 0.0]
    housing_mass: 1.5
  - type: mrr2
    name: elbow
    can_node_id: 3
    axis: [-1, 0, 0]
    tube: [0.0, 0.380, 0.0]
    tube_mass: 1.3
  - type: gripper_roll
    name: gripper_roll
    can_node_id: 6
    axis: [0, 1, 0]
