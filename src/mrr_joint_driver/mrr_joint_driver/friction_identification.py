"""Friction identification of one joint module: velocity sweep + breakaway ramps, per direction.

Procedure (works on anything with the cycle-level :class:`TorqueBench` API: a torque command in
TORQUE mode and the position/velocity the driver sees, once per driver cycle). The emulated module
is :class:`~mrr_experiments.module_bench.ModuleBench`: the driver core's TORQUE mode at 250 Hz,
DBC frames to the emulated firmware (1 kHz torque loop, encoder quantisation, its velocity
estimate) and the plant with the truth friction; the sweep's velocity loop closes on the STATE
frames' velocity, exactly as it would through the driver on a real module. (The idealised
:class:`~mrr_experiments.friction_experiment.FrictionBench` has the same API, with the truth.)

1. Breakaway: from rest, ramp the motor torque slowly in TORQUE mode until the joint moves (the
   measured position leaves rest by a few encoder counts); the torque of the last cycle at rest
   is the static friction f_s (averaged over several positions, since a harmonic drive's friction
   ripples with position).
2. Velocity sweep: hold a series of constant velocities with a PI velocity loop in TORQUE mode
   (no load on the link); at steady state the motor torque equals the friction, eq. (2-3):
   F(v) = f_c + (f_s - f_c) exp(-(v / f_t)^2) + b v.
3. Fit per direction: with f_s from step 1, F - f_s E = f_c (1 - E) + b v with
   E = exp(-(v / f_t)^2) is linear in (f_c, b) for a given f_t; f_t is found by a golden-section
   search (after a log grid) on the least-squares residual.

The result is a :class:`~mrr_model.friction.FrictionParams` written to a params YAML that
the driver loads as its nominal model. With the drive's ripple periods per revolution
given, the position ripple is separated first (its amplitude is identified, its phase is
reported in the YAML).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
import yaml
from mrr_model.friction import DIRECTIONS, STRIBECK_EXPONENT, DirectionalFriction, FrictionParams

#: Default sweep speeds, rad/s (dense at low speed, where the Stribeck term lives).
DEFAULT_SPEEDS: tuple[float, ...] = (
    0.004,
    0.007,
    0.01,
    0.014,
    0.018,
    0.022,
    0.027,
    0.033,
    0.04,
    0.05,
    0.07,
    0.1,
    0.2,
    0.4,
    0.7,
    1.0,
)


#: Proportional gain of the sweep's velocity loop, as a fraction of J / cycle (-). Through the
#: firmware the loop closes on STATE velocity one cycle old and filtered (3 ms): 0.6 made the
#: large module's fast sweep points oscillate (stick-slip, points dropped); 0.45 keeps margin.
VELOCITY_LOOP_GAIN = 0.45


class IdentificationError(RuntimeError):
    """The identification could not be carried out (joint never moved, too few points, ...)."""


@dataclass
class SweepPoint:
    """One steady-state point of the sweep: mean speed (rad/s) and mean friction (N·m).

    ``positions``/``torques`` hold the window's samples (rad, N·m) for the ripple fit.
    """

    speed: float
    friction: float
    positions: list[float] = field(default_factory=list, repr=False)
    torques: list[float] = field(default_factory=list, repr=False)


@dataclass
class DirectionFit:
    """Identified parameters of one direction and the data behind them."""

    params: DirectionalFriction
    breakaways: list[float]
    points: list[SweepPoint]
    rms_residual: float
    ripple_sin: float = 0.0
    ripple_cos: float = 0.0


class TorqueBench(Protocol):
    """What the identification needs: TORQUE-mode commands and the driver's view, per cycle."""

    cycle_dt: float  # driver cycle, s
    encoder_resolution: float  # rad per count (0 for a continuous position)

    @property
    def inertia(self) -> float:
        """J_m + J_l, kg·m² (a design datum; it only sets the velocity-loop gain)."""
        ...

    @property
    def rated_torque(self) -> float:
        """Motor torque limit, N·m."""
        ...

    @property
    def measured_position(self) -> float:
        """Joint position the driver sees, rad."""
        ...

    @property
    def measured_velocity(self) -> float:
        """Joint velocity the driver sees, rad/s."""
        ...

    def torque_mode(self, torque: float) -> None:
        """Command motor torque ``torque`` (N·m) in TORQUE mode."""
        ...

    def cycle(self) -> None:
        """Run one driver cycle."""
        ...


def _still(bench: TorqueBench, before: float) -> bool:
    """True if the measured position did not change by a count over the last cycle."""
    return abs(bench.measured_position - before) < max(0.5 * bench.encoder_resolution, 1e-12)


def _run_cycle(bench: TorqueBench, command: float) -> None:
    bench.torque_mode(command)
    bench.cycle()


def measure_breakaway(
    bench: TorqueBench,
    direction: int,
    ramp_rate: float,
    max_torque: float,
    *,
    moved_counts: float = 3.0,
) -> tuple[float, float]:
    """Ramp the motor torque from rest until the joint moves.

    Args:
        bench: The joint.
        direction: +1 or -1.
        ramp_rate: Torque ramp rate, N·m/s.
        max_torque: Give up above this torque, N·m.
        moved_counts: Motion from rest, in encoder counts, that counts as "moved".

    Returns:
        (|torque| of the last cycle before the motion N·m, position rad).

    Raises:
        IdentificationError: if the joint does not move below ``max_torque``.
    """
    cycle_dt = bench.cycle_dt
    # Stop first (the joint sticks under zero torque once friction has braked it).
    for _ in range(int(2.0 / cycle_dt)):
        before = bench.measured_position
        _run_cycle(bench, 0.0)
        if _still(bench, before) and bench.measured_velocity == 0.0:
            break
    for _ in range(3):  # let the velocity estimate settle at rest
        _run_cycle(bench, 0.0)
    rest = bench.measured_position
    threshold = max(moved_counts * bench.encoder_resolution, 1e-12)
    torque = 0.0
    while torque < max_torque:
        previous = torque
        torque += ramp_rate * cycle_dt
        _run_cycle(bench, direction * torque)
        if abs(bench.measured_position - rest) > threshold:
            return previous, rest
    raise IdentificationError(f"joint did not break away below {max_torque} N·m")


def measure_sweep_point(
    bench: TorqueBench,
    velocity: float,
    *,
    settle_time: float,
    window_time: float,
    gains: tuple[float, float],
    start_command: float = 0.0,
) -> tuple[SweepPoint | None, float]:
    """Hold ``velocity`` (rad/s, signed) with a PI loop; return the steady-state mean point.

    Returns:
        (the point, or None if the joint stuck at any time in the averaging window (stick-slip
        below the Stribeck region: such a window does not measure kinetic friction); the last
        torque command, N·m, to start the next point from).
    """
    cycle_dt = bench.cycle_dt
    kp, ki = gains
    integral = start_command
    torques: list[float] = []
    speeds: list[float] = []
    positions: list[float] = []
    stuck = False
    n_settle = round(settle_time / cycle_dt)
    n_window = round(window_time / cycle_dt)
    command = start_command
    for k in range(n_settle + n_window):
        error = velocity - bench.measured_velocity
        integral += ki * error * cycle_dt
        command = max(-bench.rated_torque, min(bench.rated_torque, kp * error + integral))
        start_position = bench.measured_position
        _run_cycle(bench, command)
        if k >= n_settle:
            torques.append(abs(command))
            positions.append(0.5 * (start_position + bench.measured_position))
            speeds.append((bench.measured_position - start_position) / cycle_dt)
            stuck = stuck or _still(bench, start_position)
    if not speeds or stuck:
        return None, command
    return (
        SweepPoint(
            speed=abs(float(np.mean(speeds))),
            friction=float(np.mean(torques)),
            positions=positions,
            torques=torques,
        ),
        command,
    )


def remove_ripple(
    points: list[SweepPoint], periods_per_rev: float
) -> tuple[list[SweepPoint], float, float]:
    """Separate the position ripple a sin(n q) + c cos(n q) from the sweep points.

    Joint linear least squares over every sample: torque = F_i + a sin(n q) + c cos(n q), one
    friction level F_i per point and a ripple shared by all (the fast points sweep whole ripple
    periods and pin a, c down; the slow points then get their levels corrected).

    Returns:
        (points with ripple-free levels, a N·m, c N·m).
    """
    if periods_per_rev == 0.0 or not points:
        return points, 0.0, 0.0
    n_points = len(points)
    rows = sum(len(p.torques) for p in points)
    a = np.zeros((rows, n_points + 2))
    y = np.zeros(rows)
    r = 0
    for i, p in enumerate(points):
        q = np.asarray(p.positions)
        k = len(q)
        a[r : r + k, i] = 1.0
        a[r : r + k, n_points] = np.sin(periods_per_rev * q)
        a[r : r + k, n_points + 1] = np.cos(periods_per_rev * q)
        y[r : r + k] = p.torques
        r += k
    coeffs, *_ = np.linalg.lstsq(a, y, rcond=None)
    cleaned = [
        SweepPoint(
            speed=p.speed, friction=float(coeffs[i]), positions=p.positions, torques=p.torques
        )
        for i, p in enumerate(points)
    ]
    return cleaned, float(coeffs[n_points]), float(coeffs[n_points + 1])


def fit_direction(static: float, points: list[SweepPoint]) -> tuple[DirectionalFriction, float]:
    """Fit f_c, b, f_t of eq. (2-3) to sweep points with f_s given.

    Returns:
        (parameters, RMS residual N·m).

    Raises:
        IdentificationError: with fewer than 3 points.
    """
    if len(points) < 3:
        raise IdentificationError(f"need at least 3 sweep points to fit, got {len(points)}")
    v = np.array([p.speed for p in points])
    f = np.array([p.friction for p in points])

    def solve(f_t: float) -> tuple[float, float, float]:
        e = np.exp(-((v / f_t) ** STRIBECK_EXPONENT))
        a = np.column_stack((1.0 - e, v))
        coeffs, *_ = np.linalg.lstsq(a, f - static * e, rcond=None)
        f_c = min(max(float(coeffs[0]), 0.0), static)
        b = max(float(coeffs[1]), 0.0)
        model = f_c + (static - f_c) * e + b * v
        return f_c, b, float(np.sqrt(np.mean((model - f) ** 2)))

    grid = np.geomspace(max(v.min() * 0.2, 1e-5), v.max(), 200)
    residuals = [solve(g)[2] for g in grid]
    i = int(np.argmin(residuals))
    lo = grid[max(i - 1, 0)]
    hi = grid[min(i + 1, len(grid) - 1)]
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(60):  # golden-section refinement in log space
        a1 = hi - golden * (hi - lo)
        a2 = lo + golden * (hi - lo)
        if solve(a1)[2] < solve(a2)[2]:
            hi = a2
        else:
            lo = a1
    f_t = float(0.5 * (lo + hi))
    f_c, b, rms = solve(f_t)
    return DirectionalFriction(coulomb=f_c, static=static, stribeck_velocity=f_t, viscous=b), rms


@dataclass
class IdentificationResult:
    """Identified friction of both directions."""

    params: FrictionParams
    fits: dict[str, DirectionFit]

    def to_yaml_dict(self, module: str | None = None) -> dict[str, object]:
        """The params YAML document (``friction`` is FrictionParams.to_dict())."""
        doc: dict[str, object] = {"friction": self.params.to_dict()}
        doc["identification"] = {
            "module": module,
            "method": "breakaway ramps + PI velocity sweep, fit of eq. (2-3) per direction",
            "rms_residual_nm": {d: fit.rms_residual for d, fit in self.fits.items()},
            "breakaways_nm": {d: fit.breakaways for d, fit in self.fits.items()},
            "ripple_sin_cos_nm": {
                d: [fit.ripple_sin, fit.ripple_cos] for d, fit in self.fits.items()
            },
            "points": {
                d: [[p.speed, p.friction] for p in fit.points] for d, fit in self.fits.items()
            },
        }
        return doc


def identify_friction(
    bench: TorqueBench,
    *,
    speeds: tuple[float, ...] = DEFAULT_SPEEDS,
    breakaway_trials: int = 3,
    breakaway_ramp_rate: float = 4.0,
    settle_time: float = 0.6,
    window_time: float = 0.8,
    ripple_periods_per_rev: float = 0.0,
) -> IdentificationResult:
    """Identify the friction of the joint on ``bench`` (nothing else on the link).

    Args:
        bench: The joint (any object with the :class:`TorqueBench` API).
        speeds: Sweep speeds, rad/s (> 0), run in both directions.
        breakaway_trials: Breakaway ramps per direction, each after moving to a new position.
        breakaway_ramp_rate: Motor torque ramp rate for the breakaway, N·m/s.
        settle_time: Time to settle at each sweep speed, s.
        window_time: Averaging window at each sweep speed, s.
        ripple_periods_per_rev: Ripple periods per output revolution of the drive (a design
            datum of the harmonic drive); 0 to skip the ripple separation.

    Raises:
        IdentificationError: if the joint never moves or the data cannot be fitted.
    """
    inertia = bench.inertia
    cycle_dt = bench.cycle_dt
    # PI velocity loop: proportional gain well above the Stribeck slope, stable at this cycle
    # with the one-cycle delay of the STATE frames and the firmware's velocity filter.
    kp = VELOCITY_LOOP_GAIN * inertia / cycle_dt
    gains = (kp, 3.0 * kp)  # integral time kp / ki = 0.33 s
    max_torque = bench.rated_torque
    fits: dict[str, DirectionFit] = {}
    for name in DIRECTIONS:
        sign = 1 if name == "positive" else -1
        breakaways = []
        for _ in range(breakaway_trials):
            breakaways.append(measure_breakaway(bench, sign, breakaway_ramp_rate, max_torque))
            # Move on by a fraction of a revolution so the next ramp sees another position.
            _, command = measure_sweep_point(
                bench,
                sign * 0.5,
                settle_time=0.8,
                window_time=0.1,
                gains=gains,
            )
            _run_cycle(bench, 0.0)
        points = []
        command = 0.0
        for speed in sorted(speeds, reverse=True):  # from fast to slow: no breakaway each time
            point, command = measure_sweep_point(
                bench,
                sign * speed,
                settle_time=settle_time,
                window_time=window_time,
                gains=gains,
                start_command=command,
            )
            if point is not None:
                points.append(point)
        points, ripple_sin, ripple_cos = remove_ripple(points, ripple_periods_per_rev)
        # Breakaway levels corrected by the ripple at the position where each happened.
        statics = [
            f
            - ripple_sin * math.sin(ripple_periods_per_rev * q)
            - ripple_cos * math.cos(ripple_periods_per_rev * q)
            for f, q in breakaways
        ]
        params, rms = fit_direction(float(np.mean(statics)), points)
        fits[name] = DirectionFit(
            params, [f for f, _ in breakaways], points, rms, ripple_sin, ripple_cos
        )
    # The model's ripple is A sin(n q): its amplitude is the mean fitted one over directions.
    amplitude = float(np.mean([math.hypot(f.ripple_sin, f.ripple_cos) for f in fits.values()]))
    amplitude = min(amplitude, fits["positive"].params.coulomb, fits["negative"].params.coulomb)
    model = FrictionParams(
        positive=fits["positive"].params,
        negative=fits["negative"].params,
        ripple_amplitude=amplitude if ripple_periods_per_rev else 0.0,
        ripple_periods_per_rev=ripple_periods_per_rev,
    )
    return IdentificationResult(params=model, fits=fits)


def write_params_yaml(result: IdentificationResult, path: Path, module: str | None = None) -> None:
    """Write the identified parameters as the driver's nominal-model params YAML."""
    path.write_text(yaml.safe_dump(result.to_yaml_dict(module), sort_keys=False))


def load_params_yaml(path: Path) -> FrictionParams:
    """Load a nominal friction model from a params YAML (``friction:`` key or bare dict).

    Raises:
        IdentificationError: if the file cannot be read or holds no valid friction parameters.
    """
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise IdentificationError(f"cannot read friction params '{path}': {exc}") from exc
    if not isinstance(doc, dict):
        raise IdentificationError(f"'{path}' does not hold a mapping of friction parameters")
    data = doc.get("friction", doc)
    try:
        return FrictionParams.from_dict(data)
    except ValueError as exc:
        raise IdentificationError(f"invalid friction parameters in '{path}': {exc}") from exc
