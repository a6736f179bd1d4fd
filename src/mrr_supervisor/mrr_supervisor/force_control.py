"""The task-space force-control law of the door case: tau = J_b^T F_b + g(q) - D q_dot.

Thesis (5.4) gives tau = J^T F for a spatial wrench and (5.5) moves a body wrench with the
adjoint: F_s = Ad_{g^-1}^T F_b, so tau = J_s^T Ad_{g^-1}^T F_b = (Ad_{g^-1} J_s)^T F_b =
J_b^T F_b with J_b the body (Pinocchio LOCAL) Jacobian of ``tool``. App. B's elbow2.m applies
Ad_{g^-1} instead of its transpose, a mistake; this module uses J_b^T F_b directly.

Conventions (stated once, used everywhere in the supervisor):

* A wrench is ``[f_x, f_y, f_z, m_x, m_y, m_z]``: force (N) first, then moment (N·m), both in
  the ``tool`` frame, applied at the ``tool`` origin (:data:`WRENCH_ORDER`). This is
  Pinocchio's ``Force`` order and the thesis's ``F = (f, tau)`` (3.2.1).
* ``F_b`` is the wrench the arm applies to the environment (the knob). Then ``J_b^T F_b`` is
  the motor torque that produces it, and the joint torques add up as in the law above.
* The door is pulled along -y of ``tool``: the tool's +y is the gripper axis, pointing from
  the wrist centre to the knob, into the door, so pulling the knob toward the robot is -y.
  (5.1)'s ``F_b = [0, F, 0, 0, 0, 0]`` is the same wrench seen from the arm: it is the load
  the knob puts on the tool (elbow2.m adds it to the gravity load [0, 0, -30] and maps loads
  to joint torques with J^T). :func:`door_pull_wrench` returns the applied wrench
  ``[0, -F, 0, 0, 0, 0]``; a knob force sensor (the sim's ``DoorState.knob_wrench``) reads
  the same sign.

Damping. ``D`` is a diagonal joint damping. Its default :func:`default_damping` is
``D_ii = M_ii(q_ref) / T_d`` with ``T_d`` = :data:`DEFAULT_DAMPING_TIME_CONSTANT` (0.5 s): a
free link loses its speed with time constant ``T_d``. With the 250 Hz cycle and one cycle of
latency, ``D_ii * dt / M_ii = 0.008 / 0.5`` is far below the stability bound of a sampled
damper (about 1), so contact stays stable even for the light gripper roll; and it is small
enough that in a pull the damping absorbs only a few percent of the commanded force at door
speeds of a few deg/s (the door's own inertia and friction set the speed).

Torque limits. When the sum exceeds a module's rated torque, the task part
``J_b^T F_b - D q_dot`` is scaled down uniformly (not clipped per joint), so the applied
wrench keeps its direction and saturation creates no internal force; gravity is kept whole
unless it alone exceeds a limit, in which case that joint is clipped.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mrr_supervisor.exceptions import ConfigError, DimensionError
from mrr_supervisor.model import ArmModel, FloatArray, KinematicsSample

#: Order of the six wrench components (force first, then moment), in ``tool``, at its origin.
WRENCH_ORDER: tuple[str, ...] = (
    "force.x",
    "force.y",
    "force.z",
    "torque.x",
    "torque.y",
    "torque.z",
)

#: Time constant of the default joint damping, s (see the module docstring).
DEFAULT_DAMPING_TIME_CONSTANT = 0.5

#: Pull direction in ``tool``: toward the wrist centre, -y (see the module docstring).
PULL_AXIS_TOOL = np.array([0.0, -1.0, 0.0])


def door_pull_wrench(pull_force: float) -> FloatArray:
    """Wrench the gripper applies to the knob to pull the door, eq. (5.1), in ``tool``.

    Args:
        pull_force: magnitude of the pull, N (>= 0).

    Returns:
        ``[0, -pull_force, 0, 0, 0, 0]``: a pure force toward the wrist (pull), no moment.

    Raises:
        ConfigError: negative or non-finite force.
    """
    if not math.isfinite(pull_force) or pull_force < 0.0:
        raise ConfigError(f"pull force must be a finite value >= 0 N, got {pull_force}")
    wrench = np.zeros(6)
    wrench[:3] = pull_force * PULL_AXIS_TOOL
    return wrench


def default_damping(
    model: ArmModel, q_ref: ArrayLike, time_constant: float = DEFAULT_DAMPING_TIME_CONSTANT
) -> FloatArray:
    """Joint damping D_ii = M_ii(q_ref) / time_constant, N·m·s/rad.

    Args:
        model: the arm.
        q_ref: configuration the inertia is taken at, rad (e.g. the grasp pose).
        time_constant: decay time of a free link's speed, s (> 0).

    Returns:
        The n damping gains.
    """
    if not time_constant > 0.0:
        raise ConfigError(f"damping time constant must be > 0 s, got {time_constant}")
    return np.diag(model.mass_matrix(q_ref)) / time_constant


@dataclass(frozen=True)
class ForceLawTerms:
    """The terms of tau = J_b^T F_b + g(q) - D q_dot for one cycle, all in N·m, joint order.

    Attributes:
        tau: total torque after limiting; what is sent to the modules.
        wrench: J_b^T F_b before limiting.
        gravity: g(q).
        damping: -D q_dot before limiting.
        task_scale: factor (0..1] applied to ``wrench + damping`` to respect the limits.
        saturated: True where a joint's limit was active.
    """

    tau: FloatArray
    wrench: FloatArray
    gravity: FloatArray
    damping: FloatArray
    task_scale: float
    saturated: NDArray[np.bool_]

    @property
    def unlimited(self) -> FloatArray:
        """The law's torque without limits, N·m."""
        return self.wrench + self.gravity + self.damping


class ForceController:
    """Evaluates the force law with per-module torque limits.

    Args:
        model: the arm.
        damping: joint damping D, N·m·s/rad: one value for all joints, one per joint in joint
            order, or a mapping joint name -> value (missing joints get 0).
        torque_limits: per-joint limits, N·m; defaults to the URDF's rated ``effort``.

    Raises:
        ConfigError: negative damping or non-positive limits.
        DimensionError: per-joint arrays of the wrong length.
    """

    def __init__(
        self,
        model: ArmModel,
        damping: float | ArrayLike | Mapping[str, float],
        torque_limits: ArrayLike | None = None,
    ) -> None:
        self.model = model
        if isinstance(damping, Mapping):
            d = np.zeros(model.dof)
            for name, value in damping.items():
                d[model.joint_index(name)] = float(value)
        else:
            d = np.broadcast_to(np.asarray(damping, dtype=float), (model.dof,)).copy()
        if np.any(d < 0.0) or not np.all(np.isfinite(d)):
            raise ConfigError(f"joint damping must be finite and >= 0, got {d.tolist()}")
        self.damping = d
        limits = model.effort_limits if torque_limits is None else np.asarray(torque_limits, float)
        if limits.shape != (model.dof,):
            raise DimensionError("torque_limits", model.dof, limits.size)
        if np.any(limits <= 0.0):
            raise ConfigError(f"torque limits must be > 0 N·m, got {limits.tolist()}")
        self.torque_limits = limits

    def compute(
        self,
        q: ArrayLike,
        qdot: ArrayLike,
        wrench_tool: ArrayLike,
        sample: KinematicsSample | None = None,
    ) -> ForceLawTerms:
        """One evaluation of tau = J_b(q)^T F_b + g(q) - D q_dot, eqs. (5.4), (5.5).

        Args:
            q: measured joint positions, rad.
            qdot: measured joint velocities, rad/s.
            wrench_tool: F_b applied by the arm, in ``tool``, order :data:`WRENCH_ORDER`.
            sample: the model evaluated at ``q`` if the caller already has it.

        Returns:
            The law's terms and the limited torque.
        """
        if sample is None:
            sample = self.model.evaluate(q)
        qdot = np.asarray(qdot, dtype=float).reshape(-1)
        if qdot.shape[0] != self.model.dof:
            raise DimensionError("qdot", self.model.dof, qdot.shape[0])
        F = np.asarray(wrench_tool, dtype=float).reshape(-1)
        if F.shape[0] != 6:
            raise DimensionError("wrench_tool", 6, F.shape[0])
        tau_wrench = sample.body_jacobian.T @ F
        tau_damping = -self.damping * qdot
        gravity = sample.gravity
        tau, scale, saturated = self.limit(gravity, tau_wrench + tau_damping)
        return ForceLawTerms(
            tau=tau,
            wrench=tau_wrench,
            gravity=gravity.copy(),
            damping=tau_damping,
            task_scale=scale,
            saturated=saturated,
        )

    def limit(
        self, base: FloatArray, task: FloatArray
    ) -> tuple[FloatArray, float, NDArray[np.bool_]]:
        """Largest ``base + s * task`` (0 <= s <= 1) within the limits; ``base`` is clipped last.

        Args:
            base: torque kept whole if possible (gravity), N·m.
            task: torque scaled down as a whole if needed, N·m.

        Returns:
            (torque, s, saturated joints).
        """
        lim = self.torque_limits
        base_c = np.clip(base, -lim, lim)
        room_hi = lim - base_c
        room_lo = -lim - base_c
        scale = 1.0
        # on Python floats: iterating the arrays would make a numpy scalar of every element
        for t, hi, lo in zip(task.tolist(), room_hi.tolist(), room_lo.tolist(), strict=True):
            if t > hi:  # hi >= 0, so t > 0
                scale = min(scale, hi / t)
            elif t < lo:  # lo <= 0, so t < 0
                scale = min(scale, lo / t)
        scale = max(0.0, scale)
        tau = np.clip(base_c + scale * task, -lim, lim)
        saturated = (base != base_c) | (np.abs(tau) >= lim - 1e-12)
        return tau, scale, saturated


def estimate_tool_wrench(
    sample: KinematicsSample, tau_measured: ArrayLike, rcond: float = 1e-3
) -> FloatArray:
    """Wrench the arm applies at ``tool`` from the modules' torque sensors, in ``tool``.

    Inverts tau = J_b^T F_b + g(q) in the least-squares sense: F_b = (J_b^T)^+ (tau - g).
    Valid when the arm moves slowly (inertia and damping neglected). The door task calls this
    every cycle; see :func:`transpose_pinv_solve` for how it avoids an SVD there.

    Args:
        sample: the model at the measured configuration.
        tau_measured: measured joint torques, N·m.
        rcond: relative singular-value cut-off of the pseudo-inverse.

    Returns:
        The estimated wrench, order :data:`WRENCH_ORDER`.
    """
    tau = np.asarray(tau_measured, dtype=float).reshape(-1)
    if tau.shape[0] != sample.gravity.shape[0]:
        raise DimensionError("tau_measured", sample.gravity.shape[0], tau.shape[0])
    return transpose_pinv_solve(sample.body_jacobian, tau - sample.gravity, rcond)


def transpose_pinv_solve(jacobian: FloatArray, rhs: FloatArray, rcond: float) -> FloatArray:
    """``np.linalg.pinv(jacobian.T, rcond=rcond) @ rhs``, by one inverse where that is the same.

    The pseudo-inverse cuts off the singular values at or below ``rcond`` sigma_max. For a
    square Jacobian none is cut off when its condition number is below 1 / ``rcond``, and then
    (J^T)^+ = (J^-1)^T. The 2-norm condition number is bounded by the Frobenius one,
    kappa_2(J) <= ||J||_F ||J^-1||_F (which overestimates it at most n times), so whenever
    that bound is below 1 / ``rcond`` the result is (J^-1)^T rhs, from an LU inverse (about
    a fifth of the cost of the SVD). Otherwise (a Jacobian that is not square, singular, or
    within a factor n of the cut-off) it is the pseudo-inverse itself, exactly as before: near
    a singularity the weak directions are truncated, never amplified without bound.

    Args:
        jacobian: the m x n Jacobian J (6 x n for J_b).
        rhs: the n-vector to map back, e.g. tau - g.
        rcond: relative singular-value cut-off of the pseudo-inverse, in (0, 1).

    Returns:
        (J^T)^+ rhs, an m-vector.
    """
    rows, cols = jacobian.shape
    if rows == cols:
        try:
            inverse = np.linalg.inv(jacobian)
        except np.linalg.LinAlgError:  # exactly singular
            inverse = None
        if inverse is not None:
            # squared bound on the condition number, in Python floats: inf * 0 gives nan
            # without a numpy warning, and a nan or inf bound takes the pseudo-inverse
            bound_sq = float(np.vdot(jacobian, jacobian)) * float(np.vdot(inverse, inverse))
            if bound_sq * rcond * rcond < 1.0:
                return inverse.T @ rhs
    return np.linalg.pinv(jacobian.T, rcond=rcond) @ rhs


def pull_speed(sample: KinematicsSample, qdot: ArrayLike) -> float:
    """Speed of the tool along the pull axis, m/s: PULL_AXIS_TOOL . (J_b q_dot)[:3].

    With the knob grasped this is the knob's speed on its arc, r rho_dot; it needs no door
    parameter.
    """
    v = sample.body_jacobian @ np.asarray(qdot, dtype=float).reshape(-1)
    return float(PULL_AXIS_TOOL @ v[:3])


@dataclass
class PullForceRegulator:
    """Pull magnitude F for (5.1) that keeps the knob moving at ``speed``, up to ``max_force``.

    A constant F above the door's need M_f / r (5.2) accelerates the door for as long as it is
    pulled (5.1), and the arm's damping then takes up the excess: the knob never sees the
    commanded force in steady pulling. Like a person who "tries a force to let the door move"
    (thesis 5.1), this finds the need online: a PI law on the measured pull speed v,

        F_i <- F_i + k_i (v_ref - v) dt,   F = clamp(F_i + k_p (v_ref - v), 0, max_force),

    with F_i clamped to [0, max_force] (no wind-up). In steady pulling F settles at what the
    door needs at v_ref, which is (5.2) plus its viscous part, without knowing r or M_f; a
    door that needs more than ``max_force`` stalls at ``max_force``. The direction stays the
    tool's pull axis: only the magnitude of F_b adapts.

    Attributes:
        speed: wanted knob speed along the pull, m/s (> 0).
        max_force: largest pull, N (the goal's pull force).
        k_i: integral gain, N/(m/s)/s.
        k_p: proportional gain, N/(m/s): with the door and arm mass m along the pull the
            loop's damping ratio is k_p / (2 sqrt(k_i m)).
        integral: F_i, N; carried over to the next pull (the door's need is known by then).
    """

    speed: float
    max_force: float
    k_i: float = 300.0
    k_p: float = 160.0
    integral: float = 0.0

    def __post_init__(self) -> None:
        for name in ("speed", "max_force", "k_i", "k_p"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ConfigError(f"pull regulator {name} must be > 0, got {value}")

    def update(self, measured_speed: float, dt: float) -> float:
        """One cycle: the measured pull speed (m/s) and the cycle time (s) -> F, N."""
        if not math.isfinite(measured_speed) or dt <= 0.0:
            return _clamp(self.integral, 0.0, self.max_force)
        error = self.speed - measured_speed
        self.integral = _clamp(self.integral + self.k_i * error * dt, 0.0, self.max_force)
        return _clamp(self.integral + self.k_p * error, 0.0, self.max_force)

    def restart(self, fraction: float = 0.8) -> None:
        """Before a new pull: start from ``fraction`` of the force the last pull settled at."""
        self.integral *= fraction


def _clamp(value: float, lower: float, upper: float) -> float:
    """``float(np.clip(value, lower, upper))`` for one number (a NaN stays NaN), without numpy."""
    return float(min(max(value, lower), upper))
