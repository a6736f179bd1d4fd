"""Errors of the PyBullet world and the sim node (world.py, door.py, sim_node.py)."""

from __future__ import annotations


class SimError(Exception):
    """Base class of the PyBullet world's errors."""


class SimConfigError(SimError):
    """A world parameter is out of range or inconsistent; the message names it."""


class GraspError(SimError):
    """A grasp was refused (e.g. the tool is too far from the knob)."""

    def __init__(self, distance: float, tolerance: float) -> None:
        self.distance = distance
        self.tolerance = tolerance
        super().__init__(
            f"tool is {distance * 1000:.1f} mm from the knob; a grasp needs at most "
            f"{tolerance * 1000:.1f} mm"
        )
