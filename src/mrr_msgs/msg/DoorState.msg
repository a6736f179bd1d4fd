# State of the door being opened.
std_msgs/Header header
float64 angle                      # door angle about its hinge, rad, 0 = closed
float64 velocity                   # rad/s
geometry_msgs/Wrench knob_wrench   # wrench the gripper applies to the knob, in the `tool` frame
float64 knob_force_peak            # N: the largest |force| at the knob over every physics step since
                                   # the previous message (the sim; 0 from the supervisor's estimate)
