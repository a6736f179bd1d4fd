# The three-module elbow arm of Fig. 2-6 (thesis 2.1): a base support, waist, shoulder and
# elbow MRR modules with their link tubes, and a `tool` frame at the end of the last tube.
# Dimensions beyond the thesis's link lengths are assumptions.
name: three_module
description: Three-module MRR elbow arm on a base support (thesis Fig. 2-6)
base_frame: mrr_base
modules:
  - type: pedestal
    name: base_support
    height: 0.300
  - type: mrr_large
    name: waist
    can_node_id: 1
    axis: [0, 0, 1]
    tube: [0.0, 0.0, 0.150]
    lower_deg: -180.0
    upper_deg: 180.0
  - type: mrr2
    name: shoulder
    can_node_id: 2
    axis: [-1, 0, 0]
    tube: [0.0, 0.380, 0.0]
  - type: mrr2
    name: elbow
    can_node_id: 3
    axis: [-1, 0, 0]
    tube: [0.0, 0.380, 0.0]
  - type: tool_frame
    name: tool
