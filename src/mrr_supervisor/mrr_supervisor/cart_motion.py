"""Relative cart moves as a timed velocity profile, the way a mobile base executes them.

The door task asks for a planar move of ``mrr_base`` (:class:`~mrr_supervisor.door_task.
CartMoveRequest`): a translation (dx, dy) in the current base frame followed by a turn dyaw about
the waist axis. The supervisor knows nothing of where the cart stands in the world (that would
be door knowledge), so it drives the cart the way a tracked base is driven, by a velocity in its
own axes for a measured time: first the translation at ``speed``, then the turn at ``yaw_rate``,
then stop. With no turn during the translation, the base axes stay fixed in the world for that
phase, so the velocity in base axes integrates exactly to (dx, dy); the turn about the base
origin then adds dyaw. No rclpy here: the node publishes :meth:`CartMotion.velocity` every cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mrr_supervisor.exceptions import ConfigError


@dataclass(frozen=True)
class CartVelocity:
    """A velocity of ``mrr_base`` in its own axes: (vx, vy) m/s and yaw rate wz rad/s."""

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0

    @property
    def is_zero(self) -> bool:
        """True when the cart is to stand still."""
        return self.vx == 0.0 and self.vy == 0.0 and self.wz == 0.0


class CartMotion:
    """One relative move: translate (dx, dy) m, then turn dyaw rad; timed from ``start``.

    Args:
        dx: translation along the current ``mrr_base`` x, m.
        dy: translation along the current ``mrr_base`` y, m.
        dyaw: turn about the base's vertical axis after the translation, rad.
        speed: translation speed, m/s (> 0).
        yaw_rate: turn rate, rad/s (> 0).
        start: time the move starts, s (any clock, as long as :meth:`velocity` gets the same).

    Raises:
        ConfigError: a non-finite displacement or a non-positive speed.
    """

    def __init__(  # noqa: PLR0917 - a planar move has this many numbers
        self, dx: float, dy: float, dyaw: float, speed: float, yaw_rate: float, start: float
    ) -> None:
        if not all(math.isfinite(v) for v in (dx, dy, dyaw, start)):
            raise ConfigError(f"cart move must be finite, got dx={dx}, dy={dy}, dyaw={dyaw}")
        if not (speed > 0.0 and yaw_rate > 0.0):
            raise ConfigError(f"cart speed and yaw rate must be > 0, got {speed}, {yaw_rate}")
        self.dx, self.dy, self.dyaw = float(dx), float(dy), float(dyaw)
        distance = math.hypot(dx, dy)
        self.translate_time = distance / speed
        self.turn_time = abs(dyaw) / yaw_rate
        self.start = float(start)
        self._v = (
            CartVelocity(dx / self.translate_time, dy / self.translate_time)
            if self.translate_time > 0.0
            else CartVelocity()
        )
        self._w = CartVelocity(wz=dyaw / self.turn_time) if self.turn_time > 0.0 else CartVelocity()

    @property
    def duration(self) -> float:
        """Time the whole move takes, s."""
        return self.translate_time + self.turn_time

    def velocity(self, now: float) -> CartVelocity:
        """The velocity to command at ``now`` (zero before the start and after the end)."""
        t = now - self.start
        if t < 0.0 or t >= self.duration:
            return CartVelocity()
        return self._v if t < self.translate_time else self._w

    def done(self, now: float) -> bool:
        """True once the move's time is over."""
        return now - self.start >= self.duration

    def describe(self) -> str:
        """The move in words, for logs and the task."""
        return (
            f"cart moved by ({self.dx * 1e3:.0f}, {self.dy * 1e3:.0f}) mm and turned "
            f"{math.degrees(self.dyaw):.1f} deg in {self.duration:.1f} s"
        )
