# Defaults per module type (SI units; angles in degrees where the key says *_deg).
# An assembly entry overrides any of these. `macro` names the xacro macro (modules/<macro>.xacro)
# that draws the type; `module_class` is the hardware class of its CAN module(s), "large" or
# "mrr2", which selects the firmware tuning (mrr_sim.module_firmware), the truth friction
# (mrr_sim.joint_friction) and the driver's nominal friction (mrr_model.modules).
# Values the thesis does not give are marked "assumption".
mrr_large:                # the large MRR joint module, base module of Fig. 2-6 (thesis 2.2.2)
  macro: mrr_joint
  module_class: large     # friction of Table 2-1
  velocity: 1.0           # rad/s, assumption (not in the thesis)
  lower_deg: -120.0
  upper_deg: 120.0
  housing_mass: 2.5       # kg, assumption
  housing_radius: 0.065   # m, assumption (visual and inertia only)
  housing_length: 0.140   # m, assumption
  tube_mass: 0.5          # kg, MRR2 link (thesis 5.4.1)
  tube_radius: 0.035      # m, assumption
  origin: [0.0, 0.0, 0.0] # m, joint position relative to the previous module's mount
mrr2:                     # MRR2 joint module of the arm of Fig. 6-1
  macro: mrr_joint
  module_class: mrr2      # friction of Table 6-1
  velocity: 1.0           # rad/s, assumption
  lower_deg: -120.0       # shoulder / elbow range (thesis 6.2)
  upper_deg: 120.0
  housing_mass: 1.5       # kg, MRR2 joint (thesis 5.4.1)
  housing_radius: 0.055   # m, assumption
  housing_length: 0.120   # m, assumption
  tube_mass: 0.5          # kg, MRR2 link (thesis 5.4.1)
  tube_radius: 0.035      # m, assumption
  origin: [0.0, 0.0, 0.0]
dauj_wrist:
  macro: dauj_wrist
  module_class: mrr2      # the two wrist motors are MRR2-class modules (assumption)
  velocity: 1.0           # rad/s, assumption
  lower_deg: -30.0        # pitch and yaw range (thesis 6.2)
  upper_deg: 30.0
  motor_lower_deg: -180.0 # motor range (assumption): motor zero is the straight wrist, and the
  motor_upper_deg: 180.0  # +-30 deg pitch/yaw box needs more than +-90 deg of m1/m3 (4-11..4-16)
  mass: 1.2               # kg, spherical wrist (thesis 5.4.1)
  radius: 0.06            # m, assumption
  origin: [0.0, 0.0, 0.0]
spherical_wrist:          # the rigid spherical wrist of the thesis's model (3.4, 5.4): yaw and
  macro: dauj_wrist       # pitch intersect at the wrist centre as in the DAUJ, each turned by its
  module_class: mrr2      # own MRR2 module (yaw/pitch: name, axis, can_node_id); no DAUJ coupling
  velocity: 1.0           # rad/s, assumption
  lower_deg: -120.0       # an MRR2 module's range (thesis 6.2), not the DAUJ's +-30 deg
  upper_deg: 120.0
  mass: 1.2               # kg, spherical wrist (thesis 5.4.1)
  radius: 0.06            # m, assumption
  origin: [0.0, 0.0, 0.0]
gripper_roll:
  macro: gripper_roll
  module_class: mrr2      # assumption
  velocity: 2.0           # rad/s, assumption
  lower_deg: -180.0       # assumption: one full turn, cables limit it
  upper_deg: 180.0
  motor_mass: 0.2         # kg, assumption (the thesis gives no gripper mass)
  hand_mass: 0.2          # kg, assumption
  length: 0.200           # m, wrist centre to the grasp point (thesis 5.3.2)
  wrist_frame: wrist_center
  tool_frame: tool
  origin: [0.0, 0.0, 0.0]
lla_cart:
  macro: lla_cart
  length: 0.700           # m (thesis 5.3.2)
  width: 0.510            # m
  height: 0.170           # m
  axis_to_front: 0.390    # m, App. B: 700 - 620/2
  mass: 45.0              # kg, assumption
pedestal:
  macro: pedestal
  height: 0.300           # m, assumption
  radius: 0.080           # m
  mass: 5.0               # kg, assumption
tool_frame:
  macro: tool_frame
  origin: [0.0, 0.0, 0.0]
