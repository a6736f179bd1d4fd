# Parameters of the recorder /recorder (mrr_bringup.recorder_node): what the report needs.
# Not /mrr/open_door/_action/feedback: the bag writer finds no message definition for the
# action's generated FeedbackMessage type; the demo follows the feedback itself.
/recorder:
  ros__parameters:
    regex: "/joint_states|/robot_description|/sim/door|/sim/cart_pose|/mrr/[a-z_0-9]+/state|/mrr/supervisor/wrench_command|/mrr/supervisor/door_estimate|/mrr/supervisor/stage|/diagnostics"
    include_hidden: true
    compression: none
    recording: true
