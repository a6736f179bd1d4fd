"""CAN protocol of the MRR joint modules: the DBC spec and its cantools codec (no ROS)."""
