# The arm of thesis_arm.yaml without its gripper roll: five modules (waist, shoulder, elbow and
# the DAUJ wrist's two motors), with the gripper fixed to the wrist. The grasp point stays
# 0.200 m from the wrist centre (thesis 5.3.2), but the tool cannot roll: a 5-DoF arm, for
# users who build the arm without the sixth module. The URDF, the sim, the drivers (their node
# ids, classes and limits) and `./mrr bringup --assembly` all take it from this file.
name: thesis_arm_no_roll
description: 5-DoF elbow arm with DAUJ wrist and a fixed gripper on the L-LMA cart (thesis ch. 3, 5)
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
  - type: dauj_wrist
    name: wrist
    yaw: {name: wrist_yaw, axis: [0, 0, 1]}
    pitch: {name: wrist_pitch, axis: [-1, 0, 0]}
    motors:
      - {name: wrist_m1, can_node_id: 4}
      - {name: wrist_m3, can_node_id: 5}
  - type: tool_frame          # the wrist centre, as the gripper roll would declare it
    name: wrist_center
  - type: tool_frame          # the fixed gripper's grasp point, 0.200 m out along the roll axis
    name: tool
    origin: [0.0, 0.200, 0.0]
