"""Joint friction model of an MRR module (thesis ch. 2.2.1, eqs. (2-1)..(2-5)).

The same equations serve two purposes: the driver's *nominal* model (used by the passive-mode
compensator) and the emulator's *truth* plant (``mrr_sim.joint_friction``). The two only differ
in their parameters; the driver never sees the truth.

Sign convention (cross-team contract): friction ``tau_f`` acts inside the drive, between motor
and output torque sensor, and opposes the joint velocity: (J_m + J_l) qdd = tau_m - tau_f + tau_ext.
Positions in rad (joint/output side), velocities in rad/s, torques in N·m.

Model, per direction d in {positive, negative} (asymmetric, eq. (2-3) with delta = 2):

    F_d(|v|) = f_c + (f_s - f_c) * exp(-(|v| / f_t)^2) + b * |v|

scaled by a slow drift factor ``1 + drift_rate * t`` and with a position-dependent ripple
``ripple_amplitude * sin(ripple_periods_per_rev * q)`` added to the friction level, as a harmonic
drive shows. The breakaway (static) level at rest is ``F_d(0) = f_s`` (plus ripple, times drift).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, cast

import numpy as np

#: Exponent delta of the Stribeck term in eq. (2-3); 2 gives the common Gaussian shape.
STRIBECK_EXPONENT = 2.0

#: Lowest drift factor: friction never drops below 10 % of its initial level.
_MIN_DRIFT_FACTOR = 0.1


#: The two directions of motion, in the order the models and the experiments list them.
DIRECTIONS: tuple[str, ...] = ("positive", "negative")


class FrictionParamsError(ValueError):
    """Friction parameters that are physically meaningless (negative level, f_s < f_c, ...)."""


@dataclass(frozen=True)
class DirectionalFriction:
    """Friction parameters of one direction of motion (eq. (2-3)).

    Attributes:
        coulomb: Coulomb friction f_c, N·m (>= 0).
        static: Static (breakaway) friction f_s, N·m (>= coulomb).
        stribeck_velocity: Stribeck velocity f_t, rad/s (> 0).
        viscous: Viscous coefficient b, N·m·s/rad (>= 0).
    """

    coulomb: float
    static: float
    stribeck_velocity: float
    viscous: float

    def __post_init__(self) -> None:
        values = (self.coulomb, self.static, self.stribeck_velocity, self.viscous)
        if not all(math.isfinite(v) for v in values):
            raise FrictionParamsError(f"friction parameters must be finite, got {self}")
        if self.coulomb < 0.0 or self.viscous < 0.0:
            raise FrictionParamsError(
                f"coulomb ({self.coulomb}) and viscous ({self.viscous}) must be >= 0"
            )
        if self.static < self.coulomb:
            raise FrictionParamsError(
                f"static friction {self.static} N·m is below Coulomb friction {self.coulomb} N·m"
            )
        if self.stribeck_velocity <= 0.0:
            raise FrictionParamsError(
                f"stribeck_velocity must be > 0 rad/s, got {self.stribeck_velocity}"
            )

    def magnitude(self, speed: float) -> float:
        """Friction magnitude at a speed, eq. (2-3) without the sign.

        Args:
            speed: |joint velocity|, rad/s (>= 0).

        Returns:
            Friction magnitude, N·m.
        """
        s = abs(speed)
        stribeck = math.exp(-((s / self.stribeck_velocity) ** STRIBECK_EXPONENT))
        return self.coulomb + (self.static - self.coulomb) * stribeck + self.viscous * s

    def constant_part_residual(self, speed: float, constant_part: float) -> float:
        """Friction magnitude left after compensating the constant part f_m, eq. (2-5).

        Args:
            speed: |joint velocity|, rad/s.
            constant_part: Compensated constant part f_m, N·m (f_m < f_s).

        Returns:
            Residual friction magnitude, N·m.
        """
        return self.magnitude(speed) - constant_part


@dataclass(frozen=True)
class FrictionParams:
    """Full friction description of one joint module.

    Attributes:
        positive: Parameters for motion in the positive direction.
        negative: Parameters for motion in the negative direction (magnitudes, >= 0).
        ripple_amplitude: Amplitude of the position-dependent friction ripple, N·m (>= 0).
        ripple_periods_per_rev: Ripple periods per output revolution (harmonic drive), 1/rev.
        drift_rate: Relative change of the friction level per second, 1/s (slow drift, e.g.
            warm-up; negative values lower the friction over time).
    """

    positive: DirectionalFriction
    negative: DirectionalFriction
    ripple_amplitude: float = 0.0
    ripple_periods_per_rev: float = 0.0
    drift_rate: float = 0.0

    def __post_init__(self) -> None:
        if self.ripple_amplitude < 0.0 or not math.isfinite(self.ripple_amplitude):
            raise FrictionParamsError(f"ripple_amplitude must be >= 0, got {self.ripple_amplitude}")
        if self.ripple_amplitude > min(self.positive.coulomb, self.negative.coulomb) and (
            self.ripple_amplitude > 0.0
        ):
            raise FrictionParamsError(
                f"ripple_amplitude {self.ripple_amplitude} N·m exceeds the Coulomb friction; "
                "friction would change sign with position"
            )
        if not math.isfinite(self.ripple_periods_per_rev) or not math.isfinite(self.drift_rate):
            raise FrictionParamsError("ripple_periods_per_rev and drift_rate must be finite")

    def direction(self, sign: float) -> DirectionalFriction:
        """Parameters of the direction given by the sign of ``sign`` (>= 0 means positive)."""
        return self.positive if sign >= 0.0 else self.negative

    def ripple(self, position: float) -> float:
        """Position-dependent change of the friction level, N·m, at ``position`` (rad)."""
        if self.ripple_amplitude == 0.0:
            return 0.0
        return self.ripple_amplitude * math.sin(self.ripple_periods_per_rev * position)

    def drift_factor(self, time: float) -> float:
        """Multiplicative drift of the friction level at ``time`` (s since start)."""
        return max(_MIN_DRIFT_FACTOR, 1.0 + self.drift_rate * time)

    def level(
        self, direction: float, speed: float, position: float = 0.0, time: float = 0.0
    ) -> float:
        """Friction magnitude (N·m, >= 0) for motion in ``direction`` at ``speed`` (rad/s)."""
        base = self.direction(direction).magnitude(speed) + self.ripple(position)
        return max(0.0, base * self.drift_factor(time))

    def breakaway(self, direction: float, position: float = 0.0, time: float = 0.0) -> float:
        """Static friction level (N·m) that a drive torque in ``direction`` must exceed."""
        return self.level(direction, 0.0, position, time)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form for YAML/JSON (keys are the field names)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FrictionParams:
        """Build from the dict produced by :meth:`to_dict` (e.g. a loaded params YAML).

        Raises:
            FrictionParamsError: if a key is missing, unknown or a value is invalid.
        """
        try:
            directional = {}
            for key in ("positive", "negative"):
                sub = dict(data[key])
                unknown = set(sub) - {f.name for f in fields(DirectionalFriction)}
                if unknown:
                    raise FrictionParamsError(f"unknown keys in '{key}': {sorted(unknown)}")
                directional[key] = DirectionalFriction(**{k: float(v) for k, v in sub.items()})
            extra = {k: float(v) for k, v in data.items() if k not in ("positive", "negative")}
            unknown = set(extra) - {f.name for f in fields(cls)}
            if unknown:
                raise FrictionParamsError(f"unknown friction parameter keys: {sorted(unknown)}")
            return cls(**cast("dict[str, Any]", {**directional, **extra}))
        except (KeyError, TypeError) as exc:
            raise FrictionParamsError(f"malformed friction parameters {data!r}: {exc}") from exc

    def scaled(self, mismatch_pct: float, rng: np.random.Generator | None = None) -> FrictionParams:
        """A copy whose parameters are each off by ``mismatch_pct`` percent.

        Each of the eight directional parameters and the ripple amplitude is multiplied by
        ``1 + s * mismatch_pct / 100`` with an independent random sign ``s`` (so every parameter
        is wrong by exactly the mismatch, never by less). Without ``rng`` all signs are +1
        (systematic over-estimate). ``static`` is kept >= ``coulomb`` after scaling.

        Args:
            mismatch_pct: Mismatch, percent (>= 0, < 100).
            rng: Random generator choosing the signs; None for all +1.

        Returns:
            The mismatched parameters.
        """
        if not 0.0 <= mismatch_pct < 100.0:
            raise FrictionParamsError(f"mismatch_pct must be in [0, 100), got {mismatch_pct}")
        m = mismatch_pct / 100.0

        def factor() -> float:
            sign = 1.0 if rng is None else float(rng.choice((-1.0, 1.0)))
            return 1.0 + sign * m

        def scale_dir(d: DirectionalFriction) -> DirectionalFriction:
            coulomb = d.coulomb * factor()
            static = max(coulomb, d.static * factor())
            return DirectionalFriction(
                coulomb=coulomb,
                static=static,
                stribeck_velocity=d.stribeck_velocity * factor(),
                viscous=d.viscous * factor(),
            )

        positive = scale_dir(self.positive)
        negative = scale_dir(self.negative)
        ripple = self.ripple_amplitude * factor()
        ripple = min(ripple, positive.coulomb, negative.coulomb)
        return replace(self, positive=positive, negative=negative, ripple_amplitude=ripple)


def kinetic_friction(
    params: FrictionParams, velocity: float, position: float = 0.0, time: float = 0.0
) -> float:
    """Signed kinetic friction torque, eqs. (2-2), (2-3): opposes (has the sign of) velocity.

    Args:
        params: Friction parameters.
        velocity: Joint velocity, rad/s. At exactly 0 the result is 0 (eq. (2-2)); stiction at
            rest is the plant's business (see ``mrr_sim.joint_friction``).
        position: Joint position, rad (for the ripple).
        time: Time, s (for the drift).

    Returns:
        tau_f, N·m, with the sign of ``velocity`` (it is subtracted in the dynamics).
    """
    if velocity == 0.0:
        return 0.0
    sign = 1.0 if velocity > 0.0 else -1.0
    return sign * params.level(sign, abs(velocity), position, time)


def coulomb_viscous(coulomb: float, viscous: float, velocity: float) -> float:
    """Coulomb + viscous friction, eq. (2-1), N·m (``coulomb`` N·m, ``viscous`` N·m·s/rad)."""
    sign = 0.0 if velocity == 0.0 else math.copysign(1.0, velocity)
    return coulomb * sign + viscous * velocity
