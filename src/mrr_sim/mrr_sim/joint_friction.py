"""Truth friction of the emulated joint modules, with stick-slip (thesis ch. 2.2, 6.3).

The equations are the driver's (``mrr_model.friction``, eq. (2-3), asymmetric, with
position ripple and optional drift); the parameters here are the plant's truth, which the driver
never reads. ``MODULE_FRICTION`` holds the two module types of the thesis, chosen so that the
slow-ramp back-drive experiment measures the uncompensated breakaway torques of Table 2-1
("large", 36.3 / 36.2 N·m) and Table 6-1 ("mrr2", 15.0 / 19.6 N·m).

Dynamics of one joint (cross-team contract): (J_m + J_l) qdd = tau_m - tau_f + tau_ext.
``JointFriction.step`` integrates that velocity over one time step with stick-slip: a joint at
rest stays at rest while |tau_m + tau_ext| does not exceed the static level, and a moving joint
that would reverse within a step stops (sticks) at zero velocity instead.
"""

from __future__ import annotations

import math

import numpy as np
from mrr_model.friction import DirectionalFriction, FrictionParams

#: Truth friction per module type. The breakaway levels at rest (``static``) are the thesis's
#: uncompensated back-drive torques; the rest (Coulomb/Stribeck/viscous split, ripple) is a
#: plausible harmonic-drive joint, not a measured one (the thesis gives no more).
MODULE_FRICTION: dict[str, FrictionParams] = {
    # Table 2-1: large MRR joint (150 N·m rating), 36.3 N·m positive, 36.2 N·m negative.
    "large": FrictionParams(
        positive=DirectionalFriction(
            coulomb=33.4, static=36.3, stribeck_velocity=0.02, viscous=6.0
        ),
        negative=DirectionalFriction(
            coulomb=33.0, static=36.2, stribeck_velocity=0.025, viscous=5.5
        ),
        ripple_amplitude=0.45,
        ripple_periods_per_rev=4.0,
    ),
    # Table 6-1: MRR2 joint, 15.0 N·m positive, 19.6 N·m negative.
    "mrr2": FrictionParams(
        positive=DirectionalFriction(
            coulomb=13.6, static=15.0, stribeck_velocity=0.015, viscous=1.5
        ),
        negative=DirectionalFriction(
            coulomb=17.6, static=19.6, stribeck_velocity=0.02, viscous=2.0
        ),
        ripple_amplitude=0.2,
        ripple_periods_per_rev=4.0,
    ),
}


class UnknownModuleType(KeyError):
    """A module type that has no truth friction entry."""

    def __init__(self, name: str) -> None:
        self.name = name
        super().__init__(
            f"unknown module type '{name}'; known types: {', '.join(sorted(MODULE_FRICTION))}"
        )


def module_friction(name: str) -> FrictionParams:
    """Truth friction of module type ``name`` ("large" or "mrr2").

    Raises:
        UnknownModuleType: if there is no such module type.
    """
    try:
        return MODULE_FRICTION[name]
    except KeyError:
        raise UnknownModuleType(name) from None


class JointFriction:
    """Truth friction of one joint with stick-slip.

    Args:
        params: Truth friction parameters.
        rng: Optional random generator; when given, each breakaway level is scattered by a
            relative normal deviation of ``breakaway_scatter`` (a real joint never breaks away at
            exactly the same torque twice). Without it the plant is deterministic.
        breakaway_scatter: Relative standard deviation of the breakaway level (used with rng).
    """

    def __init__(
        self,
        params: FrictionParams,
        rng: np.random.Generator | None = None,
        breakaway_scatter: float = 0.005,
    ) -> None:
        if breakaway_scatter < 0.0:
            raise ValueError(f"breakaway_scatter must be >= 0, got {breakaway_scatter}")
        self.params = params
        self._rng = rng
        self._scatter = breakaway_scatter
        self._breakaway_factor = 1.0
        self._resample()

    def _resample(self) -> None:
        if self._rng is None or self._scatter == 0.0:
            self._breakaway_factor = 1.0
        else:
            deviation = float(self._rng.normal(0.0, self._scatter))
            self._breakaway_factor = max(0.5, 1.0 + deviation)

    def breakaway(self, direction: float, position: float, time: float) -> float:
        """Current static level (N·m) a drive torque in ``direction`` must exceed."""
        return self.params.breakaway(direction, position, time) * self._breakaway_factor

    def step(  # noqa: PLR0917 (signature fixed by the cross-team contract)
        self,
        velocity: float,
        position: float,
        time: float,
        drive_torque: float,
        inertia: float,
        dt: float,
    ) -> tuple[float, float]:
        """Advance the joint velocity by one step with stick-slip friction.

        Args:
            velocity: Joint velocity at the start of the step, rad/s (exactly 0.0 = stuck).
            position: Joint position, rad.
            time: Time, s.
            drive_torque: tau_m + tau_ext, N·m (everything but friction).
            inertia: J_m + J_l, kg·m² (> 0).
            dt: Time step, s (> 0).

        Returns:
            (new_velocity rad/s, friction torque tau_f N·m). tau_f is the friction over the step,
            consistent with inertia * (new_velocity - velocity) / dt = drive_torque - tau_f.
        """
        if inertia <= 0.0 or dt <= 0.0:
            raise ValueError(f"inertia ({inertia}) and dt ({dt}) must be > 0")
        if velocity == 0.0:
            direction = 1.0 if drive_torque >= 0.0 else -1.0
            static = self.breakaway(direction, position, time)
            if abs(drive_torque) <= static:
                return 0.0, drive_torque  # stuck: friction balances the drive torque
            friction = direction * static  # breakaway: friction at v = 0+ is the static level
            new_velocity = (drive_torque - friction) / inertia * dt
            return new_velocity, friction
        sign = 1.0 if velocity > 0.0 else -1.0
        friction = sign * self.params.level(sign, abs(velocity), position, time)
        new_velocity = velocity + (drive_torque - friction) / inertia * dt
        if new_velocity * velocity <= 0.0:
            # The joint reaches zero velocity within the step: it sticks there; the next step
            # decides whether the drive torque breaks it away again (possibly reversing).
            self._resample()
            new_velocity = 0.0
            friction = drive_torque + inertia * velocity / dt
        if not math.isfinite(new_velocity):
            raise FloatingPointError(
                f"joint velocity diverged (v={velocity}, drive={drive_torque}, J={inertia})"
            )
        return new_velocity, friction
