"""PASSIVE working mode: friction compensation on top of the module's TORQUE mode (thesis 2.2).

The driver calls :meth:`PassiveCompensator.update` every cycle while a module is PASSIVE and
sends the returned motor torque in the module's TORQUE mode. Three strategies:

``trend`` (thesis 2.2.1, eqs. (2-4), (2-5))
    A constant torque f_m with the sign of a given motion trend. f_m must stay below the true
    Coulomb level, or a joint once moving in the trend direction keeps moving (runaway, see
    eq. (2-5): the residual (f_c - f_m) sgn(v) + b v would then have a non-zero root at
    v = (f_m - f_c) / b). f_m is therefore ``trend_fraction`` times the *nominal* Coulomb level.
``model`` (thesis 6.3)
    No trend needed. At rest, the net external torque seen by the output torque sensor (while the
    joint is stuck it reads exactly -tau_ext) decides the trend; once it exceeds a threshold the
    static level f_s of the nominal model is compensated in that direction, so the joint breaks
    away at a small external torque. The compensation then bridges smoothly (over
    ``bridge_velocity``) into a velocity-based kinetic compensation of ``kinetic_fraction`` times
    the nominal eq. (2-3) friction, which stays below the true friction for a nominal model wrong
    by up to (1 / kinetic_fraction - 1): a released joint decelerates and sticks.
``torque_feedback`` (beyond the thesis; named there as future work)
    ``model`` plus output-torque-sensor feedback that drives the torque needed to back-drive the
    joint toward zero: a proportional term on the net external torque while stuck (open loop
    there, the sensor reading does not depend on the motor torque while the joint is stuck) and
    an integral term while moving that learns the residual friction, regulated to a small virtual
    damping so the joint still comes to rest; reset whenever the joint stops.

All strategies add the gravity feed-forward torque given per cycle. Entry is bumpless: after
:meth:`reset` the command starts at the torque the sensor measured and blends into the law over
``entry_blend_time``. A speed guard fades the compensation out above ``max_velocity`` so friction
brakes a joint that a mistuned model would otherwise accelerate.

Signs and units: torques in N·m, positive in the joint's positive direction; the measured torque
is the output torque sensor's tau_s = tau_m - tau_f - J_m qdd (contract), so the net external
torque pushing the joint (after the gravity feed-forward) is e = feedforward - tau_s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mrr_model.friction import FrictionParams

from mrr_joint_driver.exceptions import UnknownStrategy
from mrr_joint_driver.strategies import HOST_STRATEGIES

#: The host compensator's strategies (the one list: :mod:`mrr_joint_driver.strategies`).
STRATEGIES: tuple[str, ...] = HOST_STRATEGIES


@dataclass(frozen=True)
class PassiveTuning:
    """Tuning of the passive-mode compensator.

    Attributes:
        trend_fraction: ``trend``: f_m as a fraction of the nominal Coulomb friction (-).
        kinetic_fraction: ``model``: moving compensation as a fraction of the nominal friction
            (-); below 1 / (1 + mismatch) keeps it under the truth.
        static_fraction: ``model``: at-rest compensation as a fraction of the nominal static
            friction once a trend is detected (-).
        trend_threshold: Net external torque that declares a trend at rest, N·m; None for
            ``trend_threshold_fraction`` of the smaller nominal static friction.
        trend_threshold_fraction: See ``trend_threshold`` (-).
        rest_velocity: Below this speed the joint counts as at rest, rad/s.
        rest_dwell: Time at rest before the sensor is trusted to decide the trend, s (lets the
            inertial transient of stopping die out).
        sensor_time_constant: Low-pass time constant on the torque sensor, s.
        bridge_velocity: Speed over which the at-rest compensation blends into the kinetic one,
            rad/s.
        feedback_gain_rest: ``torque_feedback``: gain on the net external torque at rest (-).
        feedback_integral_gain: ``torque_feedback``: integral gain while moving, 1/s.
        feedback_leak_time: ``torque_feedback``: time constant with which the integral decays
            at rest with no push, s.
        feedback_integral_limit: ``torque_feedback``: integral limit as a fraction of the nominal
            static friction (-).
        virtual_damping: ``torque_feedback``: back-drive torque per speed kept while moving,
            N·m·s/rad; None for half the mean nominal viscous coefficient.
        max_velocity: Speed guard: compensation fades to zero between this and twice it, rad/s.
        entry_blend_time: Bumpless entry: blend from the measured torque to the law, s.
    """

    trend_fraction: float = 0.85
    kinetic_fraction: float = 0.85
    static_fraction: float = 1.0
    trend_threshold: float | None = None
    trend_threshold_fraction: float = 0.03
    rest_velocity: float = 1e-3
    rest_dwell: float = 0.02
    sensor_time_constant: float = 0.01
    bridge_velocity: float = 0.01
    feedback_gain_rest: float = 10.0
    feedback_integral_gain: float = 40.0
    feedback_leak_time: float = 0.5
    feedback_integral_limit: float = 0.3
    virtual_damping: float | None = None
    max_velocity: float = 2.0
    entry_blend_time: float = 0.1

    @classmethod
    def for_uncertainty(cls, uncertainty_pct: float, **overrides: float) -> PassiveTuning:
        """Tuning whose feed-forward margins match a stated nominal-model uncertainty.

        The constant part (trend) and the kinetic compensation stay below the truth for a nominal
        model too high by up to ``uncertainty_pct``, with 2 % left for the friction ripple:
        fraction = 0.98 / (1 + uncertainty / 100). 15 % gives the defaults (0.85); an identified
        model (about 2 %) allows 0.96.

        Args:
            uncertainty_pct: Relative error of the nominal model, percent (>= 0).
            **overrides: Other PassiveTuning fields.
        """
        if uncertainty_pct < 0.0:
            raise ValueError(f"uncertainty_pct must be >= 0, got {uncertainty_pct}")
        fraction = 0.98 / (1.0 + uncertainty_pct / 100.0)
        kw: dict[str, float] = {"trend_fraction": fraction, "kinetic_fraction": fraction}
        kw.update(overrides)
        return cls(**kw)

    def __post_init__(self) -> None:
        for name in ("trend_fraction", "kinetic_fraction", "static_fraction"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.5:
                raise ValueError(f"{name} must be in [0, 1.5], got {value}")
        positive = (
            "rest_velocity",
            "bridge_velocity",
            "sensor_time_constant",
            "max_velocity",
            "feedback_leak_time",
        )
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.trend_threshold is not None and self.trend_threshold <= 0.0:
            raise ValueError(f"trend_threshold must be > 0 N·m, got {self.trend_threshold}")


def _sign(x: float) -> int:
    return 1 if x > 0.0 else (-1 if x < 0.0 else 0)


def _smoothstep(x: float) -> float:
    """0 at x <= 0, 1 at x >= 1, C1-smooth between."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * (3.0 - 2.0 * x)


class PassiveCompensator:
    """Friction compensator of one module in PASSIVE mode.

    Args:
        nominal: The driver's nominal friction model (never the plant's truth).
        strategy: One of :data:`STRATEGIES`.
        tuning: Tuning constants.
        max_torque: Motor torque limit, N·m (the command is clamped to +-max_torque); None for
            no clamp.

    Raises:
        UnknownStrategy: if ``strategy`` is not one of :data:`STRATEGIES`.
    """

    def __init__(
        self,
        nominal: FrictionParams,
        strategy: str = "model",
        tuning: PassiveTuning | None = None,
        max_torque: float | None = None,
    ) -> None:
        self.nominal = nominal
        self.tuning = tuning or PassiveTuning()
        self.max_torque = max_torque
        self._strategy = "model"
        self._last_command = 0.0
        self._start_command = 0.0
        self._blend_time = 0.0
        self.set_strategy(strategy)
        self._trend = 0
        t = self.tuning
        smallest_static = min(nominal.positive.static, nominal.negative.static)
        self.threshold = (
            t.trend_threshold
            if t.trend_threshold is not None
            else t.trend_threshold_fraction * smallest_static
        )
        self.virtual_damping = (
            t.virtual_damping
            if t.virtual_damping is not None
            else 0.25 * (nominal.positive.viscous + nominal.negative.viscous)
        )
        self.reset(0.0, 0.0, 0.0)

    # -- configuration -------------------------------------------------------------------------
    @property
    def strategy(self) -> str:
        """The active strategy name."""
        return self._strategy

    def set_strategy(self, name: str) -> None:
        """Select the compensation strategy (takes effect on the next update, bumplessly).

        Raises:
            UnknownStrategy: if ``name`` is not one of :data:`STRATEGIES`.
        """
        if name not in STRATEGIES:
            raise UnknownStrategy(name, STRATEGIES)
        if name != self._strategy:
            # Switching strategy mid-PASSIVE: re-blend from the last command, no torque step.
            self._start_command = self._last_command
            self._blend_time = 0.0
        self._strategy = name

    @property
    def trend(self) -> int:
        """The motion trend of the ``trend`` strategy: +1, -1 or 0 (none given)."""
        return self._trend

    def set_trend(self, trend: int) -> None:
        """Set the motion trend for the ``trend`` strategy (thesis 2.2.1).

        Args:
            trend: +1 (positive), -1 (negative) or 0 (no trend: no constant part compensated).

        Raises:
            ValueError: if ``trend`` is not -1, 0 or +1.
        """
        if trend not in (-1, 0, 1):
            raise ValueError(f"motion trend must be -1, 0 or +1, got {trend}")
        self._trend = int(trend)

    @property
    def last_command(self) -> float:
        """The last motor torque command returned, N·m (the bumpless start of the next mode)."""
        return self._last_command

    @property
    def detected_trend(self) -> int:
        """The trend the sensor decided at rest (``model``/``torque_feedback``), or 0."""
        return self._latched

    @property
    def external_torque_estimate(self) -> float:
        """Filtered net external torque pushing the joint, e = feedforward - tau_s, N·m."""
        return self._net_external

    # -- cycle ---------------------------------------------------------------------------------
    def reset(
        self,
        position: float,
        velocity: float,
        measured_torque: float,
        applied_torque: float | None = None,
    ) -> None:
        """Start (or restart) PASSIVE bumplessly; call on entry to the mode.

        Args:
            position: Joint position, rad.
            velocity: Joint velocity, rad/s.
            measured_torque: Output torque sensor reading tau_s, N·m.
            applied_torque: The motor torque in effect before entry, N·m, if the caller knows it
                (e.g. the last TORQUE command); otherwise the measured torque is used, which is
                the torque the link receives, so the link sees no step either way.
        """
        del position, velocity  # the law is memoryless in both; kept for the contract
        start = measured_torque if applied_torque is None else applied_torque
        self._start_command = float(start)
        self._last_command = float(start)
        self._blend_time = 0.0
        self._filtered_torque = float(measured_torque)
        self._net_external = 0.0
        self._rest_time = 0.0
        self._latched = 0
        self._was_moving = False
        self._integral = 0.0
        self._last_proportional = 0.0

    def update(
        self,
        position: float,
        velocity: float,
        measured_torque: float,
        feedforward_torque: float,
        dt: float,
    ) -> float:
        """One control cycle: the motor torque to command in the module's TORQUE mode.

        Args:
            position: Joint position, rad.
            velocity: Joint velocity, rad/s.
            measured_torque: Output torque sensor reading tau_s, N·m.
            feedforward_torque: Gravity (or other) feed-forward torque, N·m, from the supervisor.
            dt: Time since the previous update, s (> 0).

        Returns:
            Motor torque command, N·m.
        """
        if not dt > 0.0 or not math.isfinite(dt):
            raise ValueError(f"dt must be a finite positive time in s, got {dt}")
        t = self.tuning
        alpha = dt / (t.sensor_time_constant + dt)
        self._filtered_torque += alpha * (measured_torque - self._filtered_torque)
        self._net_external = feedforward_torque - self._filtered_torque
        speed = abs(velocity)
        at_rest = speed < t.rest_velocity
        self._rest_time = self._rest_time + dt if at_rest else 0.0

        if self._strategy == "trend":
            compensation = self._trend_law()
        else:
            compensation = self._model_law(position, velocity, at_rest, dt)
            if self._strategy == "torque_feedback":
                compensation += self._feedback_law(velocity, at_rest, dt)

        # Speed guard: no compensation far above the passive guiding speeds.
        guard = 1.0 - _smoothstep((speed - t.max_velocity) / t.max_velocity)
        law = feedforward_torque + guard * compensation

        self._blend_time += dt
        if self._blend_time < t.entry_blend_time:
            weight = _smoothstep(self._blend_time / t.entry_blend_time)
            command = (1.0 - weight) * self._start_command + weight * law
        else:
            command = law
        if self.max_torque is not None:
            command = max(-self.max_torque, min(self.max_torque, command))
        self._last_command = command
        return command

    # -- strategies ----------------------------------------------------------------------------
    def _trend_law(self) -> float:
        """Constant part f_m with the sign of the motion trend, eqs. (2-4), (2-5)."""
        if self._trend == 0:
            return 0.0
        f_m = self.tuning.trend_fraction * self.nominal.direction(self._trend).coulomb
        return self._trend * f_m

    def _update_latch(self, velocity: float, at_rest: bool) -> None:
        """Decide the trend from the sensor while stuck; forget it when fully moving or stopped."""
        t = self.tuning
        if at_rest:
            if self._was_moving:
                # Just stopped: the latch belonged to the last breakaway. Re-decide only after
                # the dwell, so the inertial transient of stopping cannot trigger a breakaway.
                self._latched = 0
            elif self._rest_time >= t.rest_dwell:
                e = self._net_external
                if abs(e) > self.threshold:
                    self._latched = _sign(e)
                elif abs(e) < 0.5 * self.threshold:  # hysteresis band between
                    self._latched = 0
        elif abs(velocity) >= t.bridge_velocity:
            self._latched = 0
        self._was_moving = not at_rest

    def _model_law(self, position: float, velocity: float, at_rest: bool, dt: float) -> float:
        """Sensor-detected breakaway + velocity-based compensation bridging stiction (6.3)."""
        del position, dt  # ripple phase unknown to the nominal model; not compensated
        t = self.tuning
        self._update_latch(velocity, at_rest)
        static_part = 0.0
        if self._latched != 0:
            static_part = (
                self._latched * t.static_fraction * self.nominal.direction(self._latched).static
            )
        if velocity == 0.0:
            return static_part
        direction = 1.0 if velocity > 0.0 else -1.0
        kinetic = direction * t.kinetic_fraction * self.nominal.level(direction, abs(velocity))
        weight = _smoothstep(abs(velocity) / t.bridge_velocity)
        return (1.0 - weight) * static_part + weight * kinetic

    def _feedback_law(self, velocity: float, at_rest: bool, dt: float) -> float:
        """Torque-sensor feedback driving the back-drive torque toward zero.

        While stuck the sensor reads the net external torque e whatever the motor does, so a
        proportional term K (|e| - threshold) is safe there (open loop) and an integral term ramps
        the torque until the joint breaks away. While moving the integral keeps e at the small
        virtual damping D v (so a released joint still comes to rest). With no push at rest the
        integral leaks away. The proportional term is handed over to the integral when motion
        starts, so there is no torque step.
        """
        t = self.tuning
        e = self._net_external
        limit = t.feedback_integral_limit * max(
            self.nominal.positive.static, self.nominal.negative.static
        )
        proportional = 0.0
        if at_rest:
            if self._rest_time >= t.rest_dwell and abs(e) > self.threshold:
                excess = e - math.copysign(self.threshold, e)
                self._integral += t.feedback_integral_gain * excess * dt
                proportional = t.feedback_gain_rest * excess
            else:
                self._integral *= math.exp(-dt / t.feedback_leak_time)
        else:
            if self._last_proportional != 0.0:
                self._integral += self._last_proportional  # bumpless hand-over
            self._integral += t.feedback_integral_gain * (e - self.virtual_damping * velocity) * dt
        self._integral = max(-limit, min(limit, self._integral))
        self._last_proportional = proportional
        return self._integral + proportional
