"""Relative cart moves as a timed velocity profile, the way a mobile base executes them.

The door task asks for a planar move of ``mrr_base`` (:class:`~mrr_supervisor.door_task.
CartMoveRequest`): a translation (dx, dy) in the current base frame followed by a turn dyaw about
the waist axis. The supervisor knows nothing of where the cart stands in the world (that would
be door knowledge), so it drives the cart the way a tracked base is driven, by a velocity in its
own axes for a measured time: first the translation at ``speed``, then the turn at ``yaw_rate``,
then stop. With no turn during the translation, the base axes stay fixed in the world for that
phase, so the velocity in base axes integrates exactly to (dx, dy); the turn about the base
origin then adds dyaw. No rclpy here: the node publishes :meth:`CartMotion.velocity` every cycle.

Each phase is a trapezoid: the speed ramps up and down at ``acceleration`` (``yaw_acceleration``
for the turn), or a triangle when the phase is too short to reach its speed. A base that steps
its velocity drags the passive arm, grasped to the door, along with an impact: 47 N at the knob
where the translation stepped into the turn, in the demo's force run (issue 23). 0 keeps the
step.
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


class _Phase:
    """One straight phase of a move: ``length`` at up to ``speed``, ramped at ``acceleration``.

    0 steps to ``speed``. :meth:`speed_at` integrates to ``length`` over :attr:`duration`.
    """

    def __init__(self, length: float, speed: float, acceleration: float) -> None:
        self.length, self.acceleration = length, acceleration
        if length == 0.0:
            self.peak, self.ramp, self.duration = 0.0, 0.0, 0.0
        elif acceleration <= 0.0:
            self.peak, self.ramp, self.duration = speed, 0.0, length / speed
        else:
            self.peak = min(speed, math.sqrt(acceleration * length))  # a triangle if short
            self.ramp = self.peak / acceleration
            self.duration = length / self.peak + self.ramp

    def speed_at(self, t: float) -> float:
        """The speed at ``t`` s into the phase (0 outside it)."""
        if not 0.0 <= t < self.duration:
            return 0.0
        if self.ramp == 0.0:
            return self.peak
        return min(self.peak, self.acceleration * t, self.acceleration * (self.duration - t))


class CartMotion:
    """One relative move: translate (dx, dy) m, then turn dyaw rad; timed from ``start``.

    Args:
        dx: translation along the current ``mrr_base`` x, m.
        dy: translation along the current ``mrr_base`` y, m.
        dyaw: turn about the base's vertical axis after the translation, rad.
        speed: translation speed, m/s (> 0).
        yaw_rate: turn rate, rad/s (> 0).
        start: time the move starts, s (any clock, as long as :meth:`velocity` gets the same).
        acceleration: the translation's ramps, m/s² (0: a step to ``speed``).
        yaw_acceleration: the turn's ramps, rad/s² (0: a step to ``yaw_rate``).

    Raises:
        ConfigError: a non-finite displacement, a non-positive speed or a negative acceleration.
    """

    def __init__(  # noqa: PLR0917 - a planar move has this many numbers
        self,
        dx: float,
        dy: float,
        dyaw: float,
        speed: float,
        yaw_rate: float,
        start: float,
        acceleration: float = 0.0,
        yaw_acceleration: float = 0.0,
    ) -> None:
        if not all(math.isfinite(v) for v in (dx, dy, dyaw, start)):
            raise ConfigError(f"cart move must be finite, got dx={dx}, dy={dy}, dyaw={dyaw}")
        if not (speed > 0.0 and yaw_rate > 0.0):
            raise ConfigError(f"cart speed and yaw rate must be > 0, got {speed}, {yaw_rate}")
        if not (acceleration >= 0.0 and yaw_acceleration >= 0.0):
            raise ConfigError(
                f"cart accelerations must be >= 0, got {acceleration}, {yaw_acceleration}"
            )
        self.dx, self.dy, self.dyaw = float(dx), float(dy), float(dyaw)
        distance = math.hypot(dx, dy)
        self._translate = _Phase(distance, speed, acceleration)
        self._turn = _Phase(abs(dyaw), yaw_rate, yaw_acceleration)
        self.translate_time = self._translate.duration
        self.turn_time = self._turn.duration
        self.start = float(start)
        self._direction = (dx / distance, dy / distance) if distance > 0.0 else (0.0, 0.0)
        self._turn_sign = math.copysign(1.0, dyaw)

    @property
    def duration(self) -> float:
        """Time the whole move takes, s."""
        return self.translate_time + self.turn_time

    def velocity(self, now: float) -> CartVelocity:
        """The velocity to command at ``now`` (zero before the start and after the end)."""
        t = now - self.start
        if t < 0.0 or t >= self.duration:
            return CartVelocity()
        if t < self.translate_time:
            v = self._translate.speed_at(t)
            return CartVelocity(v * self._direction[0], v * self._direction[1])
        return CartVelocity(wz=self._turn_sign * self._turn.speed_at(t - self.translate_time))

    def done(self, now: float) -> bool:
        """True once the move's time is over."""
        return now - self.start >= self.duration

    def describe(self) -> str:
        """The move in words, for logs and the task."""
        return (
            f"cart moved by ({self.dx * 1e3:.0f}, {self.dy * 1e3:.0f}) mm and turned "
            f"{math.degrees(self.dyaw):.1f} deg in {self.duration:.1f} s"
        )
