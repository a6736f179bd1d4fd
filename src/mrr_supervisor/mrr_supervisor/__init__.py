"""Supervisor: Pinocchio task-space force control and the door-opening task."""
