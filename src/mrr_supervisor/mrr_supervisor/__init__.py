"""Supervisor: Pinocchio task-space force control and the door-opening task.

Pure core (no ROS):

* :mod:`mrr_supervisor.model`: :class:`~mrr_supervisor.model.ArmModel` from the URDF text
  (forward kinematics, body/spatial Jacobians, g(q)).
* :mod:`mrr_supervisor.force_control`: tau = J_b^T F_b + g(q) - D q_dot with torque limits.
* :mod:`mrr_supervisor.ik`: damped-least-squares IK and joint-space interpolation.
* :mod:`mrr_supervisor.door_task`: the stages of thesis 5.3.1, one call per control cycle.
* :mod:`mrr_supervisor.thesis_kinematics`: the thesis's own PoE equations, as a reference.
"""
