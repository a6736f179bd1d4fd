"""Inverse kinematics (damped least squares) and joint-space motion within velocity limits.

Used by the approach stage (thesis 5.3.1, stage 1: position control to the pre-grasp and the
grasp pose) and by the position-control baseline, which re-solves every cycle from the last
solution.

The error of a pose is the body twist that carries the current tool pose to the target in unit
time, ``e = log(g(q)^-1 g_target)`` (rows (v, w), in ``tool``); one step solves
``(J^T J + lambda^2 I) dq = J^T W e`` with ``J = Jlog6 * J_b`` (the exact derivative of the
log error), weights ``W`` that make 1 rad of orientation error count like
``orientation_weight`` metres, and a cap on the step size. Joint limits are enforced by
projection after every step.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from mrr_supervisor.exceptions import ConfigError, DimensionError
from mrr_supervisor.model import ArmModel, FloatArray


@dataclass(frozen=True)
class IkOptions:
    """Settings of :func:`solve_ik`.

    Attributes:
        max_iterations: iterations per attempt.
        damping: lambda of the damped least squares, in the units of the weighted error (m).
        max_step: largest joint change per iteration, rad.
        position_tolerance: success threshold on the position error, m.
        orientation_tolerance: success threshold on the orientation error, rad.
        orientation_weight: metres one radian of orientation error counts for.
        restarts: extra attempts from seeded random configurations when the first fails.
        seed: seed of those configurations (the solver is deterministic).
    """

    max_iterations: int = 200
    damping: float = 1e-3
    max_step: float = 0.2
    position_tolerance: float = 1e-4
    orientation_tolerance: float = 1e-3
    orientation_weight: float = 0.3
    restarts: int = 4
    seed: int = 0


@dataclass(frozen=True)
class IkResult:
    """Outcome of :func:`solve_ik`.

    Attributes:
        success: both errors within tolerance and ``q`` within the joint limits.
        q: the best configuration found, rad (within the limits).
        position_error: distance of the tool from the target position there, m.
        orientation_error: angle between the tool and the target orientation there, rad.
        iterations: iterations used, over all attempts.
        message: what happened, for logs and action results.
    """

    success: bool
    q: FloatArray
    position_error: float
    orientation_error: float
    iterations: int
    message: str


def pose_error(model: ArmModel, q: ArrayLike, target: ArrayLike) -> FloatArray:
    """Body twist ``log(g(q)^-1 g_target)`` from the tool to the target, rows (v, w), in tool."""
    g = pin.SE3(model.tool_pose(q))
    return np.array(pin.log6(g.actInv(pin.SE3(np.asarray(target, dtype=float)))).vector)


def _attempt(
    model: ArmModel, target: pin.SE3, q0: FloatArray, opts: IkOptions, weights: FloatArray
) -> tuple[FloatArray, float, float, int]:
    lo, hi = model.lower_limits, model.upper_limits
    q = np.clip(q0, lo, hi)
    best = (q.copy(), np.inf, np.inf)
    best_cost = np.inf
    lam2 = opts.damping**2
    for it in range(1, opts.max_iterations + 1):
        sample = model.evaluate(q)
        current_to_target = pin.SE3(sample.tool_pose).actInv(target)
        err = np.array(pin.log6(current_to_target).vector)
        pos_err = float(np.linalg.norm(current_to_target.translation))
        rot_err = float(np.linalg.norm(err[3:]))
        cost = pos_err + opts.orientation_weight * rot_err
        if cost < best_cost:
            best_cost = cost
            best = (q.copy(), pos_err, rot_err)
        if pos_err <= opts.position_tolerance and rot_err <= opts.orientation_tolerance:
            return q, pos_err, rot_err, it
        # d/dq log(g^-1 g_t) = -Jlog6(g_t^-1 g) J_b; we step along +e.
        J = np.array(pin.Jlog6(current_to_target.inverse())) @ sample.body_jacobian
        Jw = weights[:, None] * J
        dq = np.linalg.solve(Jw.T @ Jw + lam2 * np.eye(model.dof), Jw.T @ (weights * err))
        step = float(np.max(np.abs(dq)))
        if step > opts.max_step:
            dq *= opts.max_step / step
        q = np.clip(q + dq, lo, hi)
        if step < 1e-12:
            break
    q, pos_err, rot_err = best
    return q, pos_err, rot_err, opts.max_iterations


def solve_ik(
    model: ArmModel,
    target_pose: ArrayLike,
    q_seed: ArrayLike,
    options: IkOptions | None = None,
) -> IkResult:
    """Joint positions that put ``tool`` at ``target_pose`` (in ``base_frame``).

    Args:
        model: the arm.
        target_pose: 4x4 target pose of the tool in ``base_frame``.
        q_seed: starting configuration, rad (the measured one, for a solution close to it).
        options: solver settings.

    Returns:
        The result; ``success`` is False (with the residual in the message) when the target is
        out of reach or outside the joint limits.
    """
    opts = options or IkOptions()
    if opts.max_iterations < 1 or opts.damping < 0.0 or opts.max_step <= 0.0:
        raise ConfigError(f"invalid IK options: {opts}")
    target_arr = np.asarray(target_pose, dtype=float)
    if target_arr.shape != (4, 4):
        raise DimensionError("target_pose (4x4 rows)", 4, target_arr.shape[0])
    target = pin.SE3(target_arr)
    q_seed = np.asarray(q_seed, dtype=float).reshape(-1)
    if q_seed.shape[0] != model.dof:
        raise DimensionError("q_seed", model.dof, q_seed.shape[0])
    weights = np.array([1.0, 1.0, 1.0, *([opts.orientation_weight] * 3)])
    rng = np.random.default_rng(opts.seed)
    lo = np.maximum(model.lower_limits, -np.pi)
    hi = np.minimum(model.upper_limits, np.pi)
    seeds = [q_seed] + [rng.uniform(lo, hi) for _ in range(opts.restarts)]
    total = 0
    best: tuple[FloatArray, float, float] | None = None
    for seed_q in seeds:
        q, pos_err, rot_err, used = _attempt(model, target, seed_q, opts, weights)
        total += used
        if best is None or pos_err + opts.orientation_weight * rot_err < (
            best[1] + opts.orientation_weight * best[2]
        ):
            best = (q, pos_err, rot_err)
        if pos_err <= opts.position_tolerance and rot_err <= opts.orientation_tolerance:
            return IkResult(
                True,
                q,
                pos_err,
                rot_err,
                total,
                f"converged in {total} iterations ({pos_err * 1e3:.3f} mm, "
                f"{np.degrees(rot_err):.4f} deg)",
            )
    assert best is not None
    q, pos_err, rot_err = best
    return IkResult(
        False,
        q,
        pos_err,
        rot_err,
        total,
        f"no joint configuration within the limits reaches the target: best residual "
        f"{pos_err * 1e3:.1f} mm and {np.degrees(rot_err):.2f} deg after {len(seeds)} attempts "
        f"(tolerance {opts.position_tolerance * 1e3:.2f} mm, "
        f"{np.degrees(opts.orientation_tolerance):.3f} deg)",
    )


def offset_along_tool(pose: ArrayLike, distance: float, axis: int = 1) -> FloatArray:
    """The pose moved ``distance`` m along its own axis ``axis`` (0 x, 1 y, 2 z).

    The pre-grasp pose is the grasp pose moved back along the gripper axis:
    ``offset_along_tool(grasp, -standoff)``.
    """
    out = np.array(pose, dtype=float)
    out[:3, 3] += distance * out[:3, axis]
    return out


# --------------------------------------------------------------------------- trajectories
_PEAK_RATE = 1.875  # max of ds/dtau of the quintic 10 t^3 - 15 t^4 + 6 t^5


@dataclass(frozen=True)
class JointTrajectory:
    """Rest-to-rest quintic (minimum-jerk) segments through joint-space waypoints.

    Attributes:
        waypoints: k+1 configurations, rad.
        durations: k segment durations, s.
    """

    waypoints: tuple[FloatArray, ...]
    durations: tuple[float, ...]

    @property
    def duration(self) -> float:
        """Total time, s."""
        return float(sum(self.durations))

    @property
    def final(self) -> FloatArray:
        """Last waypoint, rad."""
        return self.waypoints[-1]

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        """Position (rad) and velocity (rad/s) at time ``t`` s from the start (clamped)."""
        if t <= 0.0:
            return self.waypoints[0].copy(), np.zeros_like(self.waypoints[0])
        start = 0.0
        for k, T in enumerate(self.durations):
            if t < start + T:
                tau = (t - start) / T
                s = tau**3 * (10 - 15 * tau + 6 * tau**2)
                ds = 30 * tau**2 * (1 - tau) ** 2 / T
                delta = self.waypoints[k + 1] - self.waypoints[k]
                return self.waypoints[k] + s * delta, ds * delta
            start += T
        return self.waypoints[-1].copy(), np.zeros_like(self.waypoints[-1])


def plan_joint_path(
    waypoints: Sequence[ArrayLike],
    velocity_limits: ArrayLike,
    speed_fraction: float = 0.5,
    min_segment_time: float = 0.5,
) -> JointTrajectory:
    """Time the waypoints so no joint exceeds ``speed_fraction`` of its velocity limit.

    Each segment's duration is ``max_i 1.875 |dq_i| / (speed_fraction * v_max_i)``: the peak
    speed of a quintic rest-to-rest segment is 1.875 times its mean speed.

    Args:
        waypoints: at least two configurations, rad.
        velocity_limits: per-joint speed limits, rad/s.
        speed_fraction: fraction (0, 1] of the limits to plan with.
        min_segment_time: lower bound on each segment's duration, s.

    Returns:
        The timed trajectory.
    """
    if not 0.0 < speed_fraction <= 1.0:
        raise ConfigError(f"speed_fraction must be in (0, 1], got {speed_fraction}")
    pts = tuple(np.asarray(w, dtype=float).reshape(-1) for w in waypoints)
    if len(pts) < 2:
        raise ConfigError("a joint path needs at least two waypoints")
    vmax = np.asarray(velocity_limits, dtype=float) * speed_fraction
    durations = []
    for a, b in itertools.pairwise(pts):
        if a.shape != vmax.shape or b.shape != vmax.shape:
            raise DimensionError("waypoint", vmax.shape[0], max(a.shape[0], b.shape[0]))
        durations.append(max(min_segment_time, float(np.max(_PEAK_RATE * np.abs(b - a) / vmax))))
    return JointTrajectory(pts, tuple(durations))
