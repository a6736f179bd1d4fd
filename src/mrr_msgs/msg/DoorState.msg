# State of the door being opened.
std_msgs/Header header
float64 angle                      # door angle about its hinge, rad, 0 = closed
float64 velocity                   # rad/s
geometry_msgs/Wrench knob_wrench   # wrench the gripper applies to the knob, in the `tool` frame
