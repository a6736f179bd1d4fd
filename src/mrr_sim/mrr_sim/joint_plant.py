"""Standalone 1-DoF dynamics of one joint module (cross-team contract).

    (J_m + J_l) · q̈ = τ_m − τ_f + τ_ext

with stick-slip friction τ_f inside the drive (``mrr_sim.joint_friction.JointFriction``), a brake
that locks the output, and optional hard stops. The output torque sensor sits between the drive
and the link and reads τ_s = τ_m − τ_f − J_m · q̈, so in a quasi-static back-drive τ_s ≈ −τ_ext.

The firmware (``mrr_sim.module_firmware``) talks to any object with the :class:`Plant` protocol;
this class is the standalone one, the PyBullet sim supplies another with the same two methods.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class JointMeasurement:
    """True physical state of the joint that the module's sensors observe.

    Attributes:
        position: output position, rad (truth, before encoder offset and quantisation).
        velocity: output velocity, rad/s.
        output_torque: torque the drive delivers to the link, τ_s, N·m (noise-free).
    """

    position: float
    velocity: float
    output_torque: float


class Plant(Protocol):
    """What the firmware needs from the joint dynamics: read the truth, apply the actuation."""

    def measure(self) -> JointMeasurement:
        """Current true state."""
        ...

    def apply(self, motor_torque: float, brake_engaged: bool) -> None:
        """Actuation held until the next integration step (τ_m in N·m, brake on/off)."""
        ...


class FrictionModel(Protocol):
    """The ``JointFriction.step`` API (contract)."""

    def step(  # noqa: PLR0917 - the JointFriction.step signature of the contract
        self,
        velocity: float,
        position: float,
        time: float,
        drive_torque: float,
        inertia: float,
        dt: float,
    ) -> tuple[float, float]:
        """Return (new velocity rad/s, friction torque N·m) over one step."""
        ...


class NoFriction:
    """A frictionless drive (for tests that isolate the control loops)."""

    def step(  # noqa: PLR0917 - the JointFriction.step signature of the contract
        self,
        velocity: float,
        position: float,
        time: float,
        drive_torque: float,
        inertia: float,
        dt: float,
    ) -> tuple[float, float]:
        """Integrate without friction."""
        del position, time
        return velocity + drive_torque / inertia * dt, 0.0


class JointPlant:
    """Rigid 1-DoF joint with friction, brake and hard stops, integrated by semi-implicit Euler.

    Args:
        motor_inertia: J_m, reflected motor/rotor inertia at the output, kg·m².
        link_inertia: J_l, link and load inertia about the axis, kg·m².
        friction: friction model with the ``JointFriction.step`` API.
        position: initial output position, rad.
        external_torque: τ_ext applied by the environment, N·m: a constant or a function
            (position rad, time s) -> N·m, e.g. gravity of the load.
        hard_stop_min: mechanical end stop, rad (None: none).
        hard_stop_max: mechanical end stop, rad (None: none).
    """

    def __init__(
        self,
        motor_inertia: float,
        link_inertia: float,
        friction: FrictionModel | None = None,
        *,
        position: float = 0.0,
        external_torque: float | Callable[[float, float], float] = 0.0,
        hard_stop_min: float | None = None,
        hard_stop_max: float | None = None,
    ) -> None:
        if motor_inertia < 0.0 or link_inertia < 0.0 or motor_inertia + link_inertia <= 0.0:
            raise ValueError(
                f"inertias must be >= 0 with a positive sum, got J_m={motor_inertia}, "
                f"J_l={link_inertia}"
            )
        self.motor_inertia = motor_inertia
        self.link_inertia = link_inertia
        self.friction: FrictionModel = friction if friction is not None else NoFriction()
        self.external_torque = external_torque
        self.hard_stop_min = hard_stop_min
        self.hard_stop_max = hard_stop_max
        self.time = 0.0
        self.position = float(position)
        self.velocity = 0.0
        self.acceleration = 0.0
        self.friction_torque = 0.0
        self.motor_torque = 0.0
        self.brake_engaged = True

    @property
    def inertia(self) -> float:
        """J_m + J_l, kg·m²."""
        return self.motor_inertia + self.link_inertia

    def current_external_torque(self) -> float:
        """τ_ext at the present position and time, N·m."""
        if callable(self.external_torque):
            return float(self.external_torque(self.position, self.time))
        return float(self.external_torque)

    def measure(self) -> JointMeasurement:
        """True state; τ_s = τ_m − τ_f − J_m q̈ from the last step (contract)."""
        output_torque = (
            self.motor_torque - self.friction_torque - self.motor_inertia * (self.acceleration)
        )
        return JointMeasurement(self.position, self.velocity, output_torque)

    def apply(self, motor_torque: float, brake_engaged: bool) -> None:
        """Set τ_m (N·m) and the brake for the next :meth:`step`."""
        if not math.isfinite(motor_torque):
            raise ValueError(f"motor torque must be finite, got {motor_torque}")
        self.motor_torque = float(motor_torque)
        self.brake_engaged = bool(brake_engaged)

    def step(self, dt: float) -> None:
        """Integrate the dynamics over ``dt`` seconds."""
        if dt <= 0.0:
            raise ValueError(f"dt must be positive, got {dt} s")
        tau_ext = self.current_external_torque()
        drive = self.motor_torque + tau_ext
        old_velocity = self.velocity
        if self.brake_engaged:
            # The brake's holding torque exceeds anything the motor and load can apply:
            # the output stops within the step and the brake reacts the whole drive torque.
            new_velocity = 0.0
            self.friction_torque = drive + self.inertia * old_velocity / dt
        else:
            new_velocity, self.friction_torque = self.friction.step(
                old_velocity, self.position, self.time, drive, self.inertia, dt
            )
        new_position = self.position + new_velocity * dt
        if self.hard_stop_max is not None and new_position > self.hard_stop_max:
            new_position, new_velocity = self.hard_stop_max, 0.0
        if self.hard_stop_min is not None and new_position < self.hard_stop_min:
            new_position, new_velocity = self.hard_stop_min, 0.0
        self.acceleration = (new_velocity - old_velocity) / dt
        self.position = new_position
        self.velocity = new_velocity
        self.time += dt
