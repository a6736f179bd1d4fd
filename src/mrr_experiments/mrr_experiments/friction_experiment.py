"""The thesis's passive-joint friction experiment, run on an emulated module (Tables 2-1, 6-1).

An external torque on the output link is ramped slowly from zero in one direction while the
joint is in the driver's PASSIVE mode (or, for "none", in TORQUE mode with a zero command), with
torque-sensor noise on. The torque at which the joint starts the rotation that carries it past
``detect_angle`` is the "external torque needed to rotate the joint". This is done for no
compensation and for each strategy, in both directions, at several seeded start positions (the
thesis rotated over 0..360 deg), and compared with the uncompensated case:
reduction = 1 - with / without (the thesis's ratio b/a).

The physics takes the driver's real path (:class:`~mrr_experiments.module_bench.ModuleBench`):
the driver core at 250 Hz, running PASSIVE on the module's TORQUE mode with its
``PassiveCompensator`` fed from decoded STATE frames, exchanges DBC-encoded frames with the emulated
module firmware (``mrr_sim.module_firmware``: modes, 1 kHz torque loop clamped to the rating,
torque-sensor noise, encoder quantisation, its filtered velocity estimate), which drives the
plant ``mrr_sim.joint_plant.JointPlant`` ((J_m + J_l) qdd = tau_m - tau_f + tau_ext with the truth
``mrr_sim.joint_friction.JointFriction``). The external torque ramp acts on the plant, and the
breakaway is read from the plant truth (the experimenter's instrument, never shown to the driver).

:class:`FrictionBench` is the idealised bench (plant + rating clamp, the compensator called
directly with the true state, no firmware) kept for unit tests of the control law in isolation.
Nothing here is typed in except the thesis reference values in :data:`THESIS_REFERENCE`, which are
labelled as such.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
from mrr_joint_driver.driver_core import DRIVER_STRATEGIES, LOOP_STRATEGY
from mrr_joint_driver.passive import PassiveCompensator, PassiveTuning
from mrr_model.friction import DIRECTIONS, FrictionParams
from mrr_model.modules import module_class as module_class_model
from mrr_sim.joint_friction import JointFriction, module_friction
from mrr_sim.joint_plant import JointPlant

from mrr_experiments.module_bench import BenchPhysics, ModuleBench, PlantReadout

#: "none" (no compensation: the joint in TORQUE mode with a zero command) and the strategies.
EXPERIMENT_STRATEGIES: tuple[str, ...] = ("none", *DRIVER_STRATEGIES)

#: The thesis's measured values (typed in, reference only): external torque to rotate, N·m.
THESIS_REFERENCE: dict[str, dict[str, object]] = {
    "large": {
        "source": "Table 2-1 (constant part compensated by motion trend)",
        "strategy": "trend",
        "none": {"positive": 36.3, "negative": 36.2},
        "compensated": {"positive": 7.6, "negative": 5.7},
    },
    "mrr2": {
        "source": "Table 6-1 (model-based compensation, no trend needed)",
        "strategy": "model",
        "none": {"positive": 15.0, "negative": 19.6},
        "compensated": {"positive": 1.53, "negative": 3.0},
    },
}


@dataclass(frozen=True)
class ModuleBenchSpec:
    """Physical data of one emulated module type for the bench.

    Attributes:
        motor_inertia: Reflected motor-side inertia J_m, kg·m².
        link_inertia: Link-side inertia J_l on the output, kg·m².
        rated_torque: Motor torque limit, N·m.
        sensor_noise: Torque-sensor noise standard deviation, N·m.
        ramp_rate: External torque ramp rate of the experiment, N·m/s.
    """

    motor_inertia: float
    link_inertia: float
    rated_torque: float
    sensor_noise: float
    ramp_rate: float


def _bench_spec(module_class: str, sensor_noise: float, ramp_rate: float) -> ModuleBenchSpec:
    """The bench of one module class: its inertias and rating are the description's."""
    facts = module_class_model(module_class)
    return ModuleBenchSpec(
        motor_inertia=facts.rotor_inertia,
        link_inertia=facts.bench_load_inertia,
        rated_torque=facts.rated_torque,
        sensor_noise=sensor_noise,
        ramp_rate=ramp_rate,
    )


MODULE_BENCH: dict[str, ModuleBenchSpec] = {
    "large": _bench_spec("large", sensor_noise=0.15, ramp_rate=6.0),
    "mrr2": _bench_spec("mrr2", sensor_noise=0.05, ramp_rate=3.0),
}


class ExperimentError(ValueError):
    """A friction experiment that cannot be run as asked (unknown module, bad argument)."""


class FrictionBench(PlantReadout):
    """Idealised bench: the plant's 1 kHz physics plus a noisy torque sensor, no firmware.

    For unit tests of the compensator's law in isolation (the experiment itself runs on
    :class:`~mrr_experiments.module_bench.ModuleBench`, through the firmware). The dynamics are
    ``mrr_sim.joint_plant.JointPlant`` (contract: (J_m + J_l) qdd = tau_m - tau_f + tau_ext,
    tau_s = tau_m - tau_f - J_m qdd) with the truth friction; the motor torque is the commanded
    torque clamped to the rated torque, and the controller sees the true position and velocity.

    Args:
        friction: Truth friction with the JointFriction ``step`` API.
        spec: Inertias, torque limit and sensor noise.
        rng: Random generator for the sensor noise; None for a noise-free sensor.
        dt: Physics step, s (the firmware's 1 kHz loop).
        position: Start position, rad.
    """

    def __init__(
        self,
        friction: JointFriction,
        spec: ModuleBenchSpec,
        rng: np.random.Generator | None = None,
        dt: float = 1e-3,
        position: float = 0.0,
    ) -> None:
        self.friction = friction
        self.spec = spec
        self.rng = rng
        self.dt = dt
        self.torque_command = 0.0
        self.external_torque = 0.0
        self.plant = JointPlant(
            spec.motor_inertia,
            spec.link_inertia,
            friction=friction,
            position=position,
            external_torque=lambda _q, _t: self.external_torque,
        )
        self.plant.apply(0.0, brake_engaged=False)

    def measured_torque(self) -> float:
        """Output torque sensor reading tau_s (with noise), N·m."""
        clean = self.plant.measure().output_torque
        if self.rng is None or self.spec.sensor_noise == 0.0:
            return clean
        return clean + float(self.rng.normal(0.0, self.spec.sensor_noise))

    def step(self) -> None:
        """Advance the physics by one step ``dt``."""
        limit = self.spec.rated_torque
        self.plant.apply(max(-limit, min(limit, self.torque_command)), brake_engaged=False)
        self.plant.step(self.dt)

    # The cycle-level bench API shared with ModuleBench (used by the identification).
    cycle_dt: float = 0.004
    encoder_resolution: float = 0.0

    @property
    def measured_position(self) -> float:
        """Position the controller sees: the truth on this ideal bench, rad."""
        return self.plant.position

    @property
    def measured_velocity(self) -> float:
        """Velocity the controller sees: the truth on this ideal bench, rad/s."""
        return self.plant.velocity

    @property
    def rated_torque(self) -> float:
        """Motor torque limit, N·m."""
        return self.spec.rated_torque

    def torque_mode(self, torque: float) -> None:
        """Command motor torque ``torque`` (N·m) from the next step on."""
        self.torque_command = torque

    def cycle(self) -> None:
        """One controller period ``cycle_dt`` of physics with no external torque."""
        self.external_torque = 0.0
        for _ in range(max(1, round(self.cycle_dt / self.dt))):
            self.step()


@dataclass
class TrialResult:
    """One ramp: the breakaway torque and where it happened."""

    strategy: str
    direction: str
    start_position: float
    torque_nm: float | None
    torque_at_detection_nm: float | None
    rest_motion_rad: float


@dataclass
class ExperimentConfig:
    """Settings of the experiment.

    Attributes:
        module: Module type, "large" or "mrr2".
        mismatch_pct: Nominal-model mismatch, percent (each parameter off by exactly this).
        seed: Seed of every random choice (mismatch signs, start positions, noise, scatter).
        trials: Ramps per direction and strategy, each at a different start position.
        driver_rate: Compensator rate, Hz (the driver's cycle).
        detect_angle: Rotation that counts as "the joint rotates", rad.
        settle_time: Time in PASSIVE with no external torque before the ramp, s.
        sensor_noise: Override of the module's torque-sensor noise, N·m (None: module default).
        nominal: Nominal model to use instead of the mismatched truth (e.g. identified).
        nominal_source: What the nominal model is, for the table and JSON.
        tuning: Compensator tuning.
        strategies: Strategies to run (always includes "none", the reference).
    """

    module: str = "large"
    mismatch_pct: float = 15.0
    seed: int = 1
    trials: int = 3
    driver_rate: float = 250.0
    detect_angle: float = math.radians(0.5)
    settle_time: float = 0.3
    sensor_noise: float | None = None
    nominal: FrictionParams | None = None
    nominal_source: str = "truth with mismatch"
    tuning: PassiveTuning = field(default_factory=PassiveTuning)
    strategies: tuple[str, ...] = EXPERIMENT_STRATEGIES


@dataclass
class ExperimentResult:
    """All results of one experiment run."""

    config: ExperimentConfig
    truth: FrictionParams
    nominal: FrictionParams
    trials: list[TrialResult]

    def mean_torque(self, strategy: str, direction: str) -> float | None:
        """Mean breakaway torque over the trials, N·m (None if any trial never rotated)."""
        values = [
            t.torque_nm for t in self.trials if t.strategy == strategy and t.direction == direction
        ]
        measured = [v for v in values if v is not None]
        if not values or len(measured) < len(values):
            return None
        return float(np.mean(measured))

    def reduction_pct(self, strategy: str, direction: str) -> float | None:
        """Reduction relative to "none" in the same direction, percent."""
        with_comp = self.mean_torque(strategy, direction)
        without = self.mean_torque("none", direction)
        if with_comp is None or without is None or without == 0.0:
            return None
        return 100.0 * (1.0 - with_comp / without)

    def to_json(self) -> dict[str, object]:
        """The JSON document of the experiment.

        Module, mismatch, seed, one result per strategy and direction (mean torque, reduction,
        trials), the settings, and the true and nominal friction models.
        """
        results = []
        for strategy in self.config.strategies:
            for direction in DIRECTIONS:
                torque = self.mean_torque(strategy, direction)
                reduction = self.reduction_pct(strategy, direction)
                trials = [
                    asdict(t)
                    for t in self.trials
                    if t.strategy == strategy and t.direction == direction
                ]
                results.append(
                    {
                        "strategy": strategy,
                        "direction": direction,
                        "torque_nm": None if torque is None else round(torque, 4),
                        "reduction_pct": None if reduction is None else round(reduction, 2),
                        "trials": trials,
                    }
                )
        cfg = self.config
        return {
            "module": cfg.module,
            "mismatch_pct": float(cfg.mismatch_pct),
            "seed": int(cfg.seed),
            "results": results,
            "settings": {
                "trials": cfg.trials,
                "driver_rate_hz": cfg.driver_rate,
                "physics_rate_hz": 1000.0,
                "physics_path": "driver core -> DBC frames -> module firmware -> joint plant",
                "detect_angle_rad": cfg.detect_angle,
                "ramp_rate_nm_per_s": MODULE_BENCH[cfg.module].ramp_rate,
                "sensor_noise_nm": self.sensor_noise,
                "nominal_source": cfg.nominal_source
                if cfg.nominal is not None
                else "truth with mismatch",
                "tuning": asdict(cfg.tuning),
            },
            "truth_friction": self.truth.to_dict(),
            "nominal_friction": self.nominal.to_dict(),
            "thesis_reference": THESIS_REFERENCE[cfg.module],
        }

    @property
    def sensor_noise(self) -> float:
        """Torque-sensor noise used, N·m."""
        if self.config.sensor_noise is not None:
            return self.config.sensor_noise
        return MODULE_BENCH[self.config.module].sensor_noise


Controller = Callable[[FrictionBench, float], float]


def run_closed_loop(
    bench: FrictionBench,
    compensator: PassiveCompensator | None,
    external_torque: Callable[[float], float],
    duration: float,
    *,
    driver_rate: float = 250.0,
    feedforward: float = 0.0,
    stop: Callable[[FrictionBench], bool] | None = None,
    record: list[tuple[float, float, float, float, float]] | None = None,
) -> None:
    """Run the bench with the compensator at the driver rate for ``duration`` s.

    Args:
        bench: The physics.
        compensator: The passive compensator, or None for a zero torque command.
        external_torque: tau_ext as a function of time since the call, N·m.
        duration: Run time, s.
        driver_rate: Compensator rate, Hz (the physics runs at 1 / bench.dt).
        feedforward: Gravity feed-forward torque given to the compensator, N·m.
        stop: Optional predicate; the run ends early once it is true.
        record: Optional list receiving (time, position, velocity, tau_ext, tau_m) per step.
    """
    steps_per_cycle = max(1, round(1.0 / (driver_rate * bench.dt)))
    cycle_dt = steps_per_cycle * bench.dt
    n_steps = round(duration / bench.dt)
    t0 = bench.time
    for k in range(n_steps):
        if k % steps_per_cycle == 0:
            if compensator is None:
                bench.torque_command = 0.0
            else:
                bench.torque_command = compensator.update(
                    bench.position, bench.velocity, bench.measured_torque(), feedforward, cycle_dt
                )
        bench.external_torque = external_torque(bench.time - t0)
        bench.step()
        if record is not None:
            record.append(
                (
                    bench.time,
                    bench.position,
                    bench.velocity,
                    bench.external_torque,
                    bench.motor_torque,
                )
            )
        if stop is not None and stop(bench):
            return


def bench_physics(module: str, spec: ModuleBenchSpec) -> BenchPhysics:
    """The :class:`BenchPhysics` of module type ``module`` with the bench data ``spec``."""
    return BenchPhysics(
        module_type=module,
        motor_inertia=spec.motor_inertia,
        link_inertia=spec.link_inertia,
        rated_torque=spec.rated_torque,
        sensor_noise=spec.sensor_noise,
    )


def module_bench(
    module: str,
    friction: JointFriction,
    nominal: FrictionParams,
    *,
    spec: ModuleBenchSpec | None = None,
    rng: np.random.Generator | None = None,
    position: float = 0.0,
    tuning: PassiveTuning | None = None,
    driver_rate: float = 250.0,
    torque_loop: bool = False,
) -> ModuleBench:
    """A :class:`ModuleBench` (driver core + firmware + plant) of module type ``module``.

    Args:
        module: Module type, "large" or "mrr2".
        friction: Truth friction of the plant.
        nominal: The driver's nominal friction model.
        spec: Bench data (default :data:`MODULE_BENCH` of the type).
        rng: Sensor-noise generator of the firmware; None for noise-free sensors.
        position: Start position, rad.
        tuning: Tuning of the driver's passive compensator.
        driver_rate: Driver cycle rate, Hz.
        torque_loop: the driver's ``torque_loop`` (the module's torque-sensor loop).
    """
    return ModuleBench(
        bench_physics(module, spec or MODULE_BENCH[module]),
        friction,
        nominal,
        tuning=tuning,
        rng=rng,
        position=position,
        driver_rate=driver_rate,
        torque_loop=torque_loop,
    )


def breakaway_ramp(
    bench: ModuleBench,
    strategy: str,
    direction: int,
    *,
    ramp_rate: float,
    max_torque: float,
    detect_angle: float,
    settle_time: float,
    record: list[tuple[float, float, float, float, float]] | None = None,
) -> tuple[float | None, float | None, float]:
    """Settle in PASSIVE (or zero-torque TORQUE for "none"), then ramp tau_ext on the link.

    The driver core switches the module bumplessly from OFF into the mode; for ``trend`` the
    motion trend is ``direction`` (given in the mode request, as the thesis did).

    Returns:
        (breakaway torque N·m or None, torque at detection N·m or None, motion during the
        settle phase rad). The breakaway torque is |tau_ext| when the joint last left rest
        (true velocity exactly zero) before it passed ``detect_angle`` from its start.
    """
    if strategy == "none":
        bench.torque_mode(0.0)
    else:
        bench.passive_mode(strategy, trend=direction)
    start = bench.position
    bench.run(settle_time, record=record)
    rest_motion = abs(bench.position - start)
    start = bench.position
    onset: dict[str, float | None] = {"torque": None}

    def stop(b: ModuleBench) -> bool:
        if b.velocity == 0.0:
            onset["torque"] = None
        elif onset["torque"] is None:
            onset["torque"] = abs(b.external_torque)
        return direction * (b.position - start) > detect_angle

    bench.run(max_torque / ramp_rate, lambda t: direction * ramp_rate * t, stop=stop, record=record)
    if direction * (bench.position - start) <= detect_angle:
        return None, None, rest_motion
    return onset["torque"], abs(bench.external_torque), rest_motion


def nominal_model(truth: FrictionParams, mismatch_pct: float, seed: int) -> FrictionParams:
    """The driver's nominal model: the truth with each parameter off by ``mismatch_pct``."""
    return truth.scaled(mismatch_pct, np.random.default_rng([seed, 1]))


def run_experiment(config: ExperimentConfig) -> ExperimentResult:
    """Run the friction experiment for all strategies and both directions.

    Raises:
        ExperimentError: for an unknown module or strategy or a bad setting.
    """
    if config.module not in MODULE_BENCH:
        raise ExperimentError(
            f"unknown module type '{config.module}'; known: {', '.join(sorted(MODULE_BENCH))}"
        )
    unknown = [s for s in config.strategies if s not in EXPERIMENT_STRATEGIES]
    if unknown:
        raise ExperimentError(
            f"unknown strategies {unknown}; known: {', '.join(EXPERIMENT_STRATEGIES)}"
        )
    if not 0.0 <= config.mismatch_pct < 100.0:
        raise ExperimentError(f"mismatch must be in [0, 100) %, got {config.mismatch_pct}")
    if config.trials < 1:
        raise ExperimentError(f"trials must be >= 1, got {config.trials}")
    strategies = config.strategies
    if "none" not in strategies:
        strategies = ("none", *strategies)
        config.strategies = strategies
    truth = module_friction(config.module)
    spec = MODULE_BENCH[config.module]
    if config.sensor_noise is not None:
        spec = ModuleBenchSpec(**{**asdict(spec), "sensor_noise": config.sensor_noise})
    nominal = config.nominal or nominal_model(truth, config.mismatch_pct, config.seed)
    positions_rng = np.random.default_rng([config.seed, 2])
    starts = positions_rng.uniform(0.0, 2.0 * math.pi, size=(len(DIRECTIONS), config.trials))
    max_ext = 1.5 * max(truth.positive.static, truth.negative.static)
    trials: list[TrialResult] = []
    for s_index, strategy in enumerate(strategies):
        for d_index, direction_name in enumerate(DIRECTIONS):
            direction = 1 if direction_name == "positive" else -1
            for trial in range(config.trials):
                rng = np.random.default_rng([config.seed, 3, s_index, d_index, trial])
                friction = JointFriction(truth, rng=rng)
                start = float(starts[d_index, trial])
                bench = module_bench(
                    config.module,
                    friction,
                    nominal,
                    spec=spec,
                    rng=rng,
                    position=start,
                    tuning=config.tuning,
                    driver_rate=config.driver_rate,
                    torque_loop=strategy == LOOP_STRATEGY,
                )
                torque, at_detection, rest_motion = breakaway_ramp(
                    bench,
                    strategy,
                    direction,
                    ramp_rate=spec.ramp_rate,
                    max_torque=max_ext,
                    detect_angle=config.detect_angle,
                    settle_time=config.settle_time,
                )
                trials.append(
                    TrialResult(
                        strategy=strategy,
                        direction=direction_name,
                        start_position=start,
                        torque_nm=torque,
                        torque_at_detection_nm=at_detection,
                        rest_motion_rad=rest_motion,
                    )
                )
    return ExperimentResult(config=config, truth=truth, nominal=nominal, trials=trials)


def format_table(result: ExperimentResult) -> str:
    """The results in the thesis's table format, with the thesis's values beside them."""
    ref = THESIS_REFERENCE[result.config.module]
    lines = [
        f"Friction experiment, module '{result.config.module}', nominal model: "
        f"{result.config.nominal_source}"
        + (f" {result.config.mismatch_pct:g} %" if result.config.nominal is None else "")
        + f", seed {result.config.seed}, "
        f"{result.config.trials} trial(s) per direction, sensor noise {result.sensor_noise:g} N·m",
        f"{'Rotate direction':<36}{'Positive':>12}{'Negative':>12}",
    ]

    def fmt(value: float | None, unit: str) -> str:
        return "no rot." if value is None else f"{value:.2f} {unit}"

    without = [result.mean_torque("none", d) for d in DIRECTIONS]
    lines.append(
        f"{'Torque without compensation (a)':<36}" + "".join(f"{fmt(v, 'Nm'):>12}" for v in without)
    )
    for strategy in result.config.strategies:
        if strategy == "none":
            continue
        with_comp = [result.mean_torque(strategy, d) for d in DIRECTIONS]
        ratios = [
            None if (w is None or a is None) else 100.0 * w / a
            for w, a in zip(with_comp, without, strict=True)
        ]
        reductions = [result.reduction_pct(strategy, d) for d in DIRECTIONS]
        lines.append(
            f"{f'Torque with {strategy} (b)':<36}"
            + "".join(f"{fmt(v, 'Nm'):>12}" for v in with_comp)
        )
        lines.append(f"{'  Ratio (b/a)':<36}" + "".join(f"{fmt(v, '%'):>12}" for v in ratios))
        lines.append(f"{'  Reduction':<36}" + "".join(f"{fmt(v, '%'):>12}" for v in reductions))
    ref_none = ref["none"]
    ref_comp = ref["compensated"]
    assert isinstance(ref_none, dict) and isinstance(ref_comp, dict)
    lines.append(f"Thesis {ref['source']} [reference values, typed from the thesis]:")
    lines.append(f"{'  without (a)':<36}" + "".join(f"{ref_none[d]:>9.2f} Nm" for d in DIRECTIONS))
    lines.append(
        f"{'  with (b), ' + str(ref['strategy']):<36}"
        + "".join(f"{ref_comp[d]:>9.2f} Nm" for d in DIRECTIONS)
    )
    lines.append(
        f"{'  Reduction':<36}"
        + "".join(f"{100.0 * (1.0 - ref_comp[d] / ref_none[d]):>10.1f} %" for d in DIRECTIONS)
    )
    return "\n".join(lines)
