"""``mrr experiment``: the thesis's friction experiment and identification, the fault campaign.

``mrr experiment friction`` ramps an external torque on an emulated module and measures the
torque that rotates the joint, with no compensation and with each passive-mode strategy
(Tables 2-1 and 6-1). ``mrr experiment identify-friction`` identifies the module's friction by a
velocity sweep, writes the params YAML the driver loads as its nominal model, and reruns the
experiment with it. Both run in-process (no ROS graph needed) on the driver's real path: the driver
core at 250 Hz exchanging DBC-encoded frames with the emulated module firmware (1 kHz torque loop,
sensor noise, encoder quantisation), which drives the joint plant with the truth friction.
``mrr experiment faults`` runs the whole graph once per fault (:mod:`mrr_bringup.fault_campaign`).
``mrr experiment doors`` runs it once per drawn door and strategy
(:mod:`mrr_bringup.door_benchmark`).
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
from pathlib import Path

from mrr_bringup.exceptions import MrrError

MODULES = ("large", "mrr2")
#: Model uncertainty assumed for an identified nominal model, % (identification on the
#: noise-free emulator is within about 1 %; margin for ripple phase and drift).
IDENTIFIED_UNCERTAINTY_PCT = 2.0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``experiment`` command and its sub-commands."""
    parser = subparsers.add_parser(
        "experiment", help="run the thesis's experiments on emulated modules"
    )
    sub = parser.add_subparsers(dest="experiment", metavar="EXPERIMENT")
    parser.set_defaults(func=lambda _args: parser.print_help() or 2)

    friction = sub.add_parser(
        "friction",
        help="passive-mode friction experiment (thesis Tables 2-1, 6-1)",
        description="Ramp an external torque slowly on an emulated module and measure the torque "
        "that rotates the joint, without compensation and with each passive strategy.",
    )
    _common(friction)
    friction.add_argument(
        "--mismatch", type=float, default=15.0, help="nominal-model mismatch, %% (default 15)"
    )
    friction.add_argument(
        "--nominal",
        type=Path,
        default=None,
        help="params YAML to use as the nominal model instead of the mismatched truth",
    )
    friction.add_argument(
        "--uncertainty",
        type=float,
        default=None,
        help="model uncertainty the compensator's margins assume, %% (default: --mismatch, "
        "or 2 with --nominal)",
    )
    friction.set_defaults(func=_friction)

    identify = sub.add_parser(
        "identify-friction",
        help="identify Coulomb, viscous and Stribeck friction per direction",
        description="Velocity sweep and breakaway ramps on an emulated module, fit of eq. (2-3) "
        "per direction, params YAML for the driver, then the friction experiment with it.",
    )
    _common(identify)
    identify.add_argument(
        "--output",
        type=Path,
        default=None,
        help="params YAML to write (default results/friction_<module>.yaml)",
    )
    identify.add_argument(
        "--identification-noise",
        type=float,
        default=0.0,
        help="torque-sensor noise during identification, N·m (default 0: noise-free emulator)",
    )
    identify.set_defaults(func=_identify)

    faults = sub.add_parser(
        "faults",
        help="inject faults during the door pull and measure what the arm did (issue 22)",
        description="Open the default door with the force strategy once per fault, and inject "
        "the fault during the pull: a kill -9, a 300 ms and a 3 s hang of every process that "
        "commands modules, a module lost (its CAN cable cut in the sim) and 2 s of 1 kHz bus "
        "garbage. The sim is the hardware and runs on, so its truth says how far the door and "
        "the joints moved after the fault; the modules' own STATUS frames say when each was "
        "held. Writes a bag per fault and faults.json / faults.md; exits 0 only if every fault "
        "was within the limits (door <= 1 deg, joints <= 0.03 rad, knob force <= 1.5 x the pull "
        "before the fault, every module held within 100 ms, the task stopped with its cause).",
    )
    _graph_run_arguments(faults, "faults")
    faults.add_argument(
        "--only", default="", help="comma-separated fault names (default: all; see faults.json)"
    )
    faults.add_argument(
        "--after-deg", type=float, default=5.0, help="inject once the pull passes this angle, deg"
    )
    faults.add_argument("--module", default="shoulder", help="the module lost mid-pull")
    faults.add_argument("--seed", type=int, default=22, help="seed of the bus garbage")
    faults.add_argument(
        "--attempts",
        type=int,
        default=3,
        help="runs per fault at most, when a run ends before its fault (a host stall)",
    )
    faults.set_defaults(func=_faults)

    doors = sub.add_parser(
        "doors",
        help="open randomized doors with closers with each strategy (issue 25)",
        description="Draw --count doors with --seed (knob radius 0.45-1.1 m and height "
        "0.85-1.15 m, pivot friction 6-30 N*m, hinge damping 0-20 N*m*s/rad, a closer of "
        "0-25 N*m/rad with a 0-10 N*m preload) and open each with every strategy in a fresh "
        "bring-up, with a bag per run. Writes doors.json, doors.md and doors.png; exits 0 "
        "only if every run whose door needs no more than the pull ceiling succeeded.",
    )
    _graph_run_arguments(doors, "doors")
    doors.add_argument("--count", type=int, default=30, help="doors to draw")
    doors.add_argument("--seed", type=int, default=1, help="seed of the draw")
    doors.add_argument(
        "--strategies",
        default="force,multimode,adaptive,position",
        help="comma-separated strategies (force, multimode, adaptive, position)",
    )
    doors.add_argument("--target-deg", type=float, default=30.0, help="target door angle, deg")
    doors.add_argument(
        "--pull-force", type=float, default=45.0, help="the goal's pull_force, the ceiling, N"
    )
    doors.set_defaults(func=_doors)


def _graph_run_arguments(parser: argparse.ArgumentParser, name: str) -> None:
    """-o, --config and --json of the experiments that run the whole graph."""
    parser.add_argument(
        "-o", "--output", type=Path, default=None, help=f"output directory (default results/{name})"
    )
    parser.add_argument("--config", type=Path, default=None, help="graph YAML (default: installed)")
    parser.add_argument("--json", type=Path, default=None, help="also write the JSON here")


def _graph_run_output(args: argparse.Namespace, name: str) -> Path:
    """Check ``--config`` and ``--json``; the output directory (default results/<name>)."""
    import os

    if args.config is not None and not args.config.is_file():
        raise MrrError(f"graph file '{args.config}' does not exist")
    _check_output(args.json)
    return args.output or Path(os.environ.get("MRR_ROOT", ".")) / "results" / name


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--module", choices=MODULES, default="large", help="module type")
    parser.add_argument("--seed", type=int, default=1, help="seed of every random choice")
    parser.add_argument("--trials", type=int, default=3, help="ramps per direction and strategy")
    parser.add_argument(
        "--noise", type=float, default=None, help="torque-sensor noise, N·m (default: module's)"
    )
    parser.add_argument("--json", type=Path, default=None, help="write all numbers to this JSON")
    parser.add_argument("--plot", type=Path, default=None, help="write a PNG plot here")


def _faults(args: argparse.Namespace) -> int:
    from mrr_bringup.fault_campaign import CampaignError, run_campaign

    if not 0.0 < args.after_deg < 25.0:
        raise MrrError(f"--after-deg must be in (0, 25) deg, got {args.after_deg}")
    if not 1 <= args.attempts <= 10:
        raise MrrError(f"--attempts must be in 1..10, got {args.attempts}")
    output = _graph_run_output(args, "faults")
    try:
        return run_campaign(
            output,
            args.config,
            [n.strip() for n in args.only.split(",") if n.strip()],
            after_deg=args.after_deg,
            module=args.module,
            seed=args.seed,
            attempts=args.attempts,
            json_file=args.json,
        )
    except CampaignError as exc:
        raise MrrError(str(exc)) from exc


def _doors(args: argparse.Namespace) -> int:
    from mrr_bringup.door_benchmark import BenchmarkError, parse_strategies, run_benchmark

    if not 1.0 <= args.pull_force <= 200.0:
        raise MrrError(f"--pull-force must be in 1..200 N, got {args.pull_force}")
    output = _graph_run_output(args, "doors")
    try:
        return run_benchmark(
            output,
            args.config,
            count=args.count,
            seed=args.seed,
            strategies=parse_strategies(args.strategies),
            target_deg=args.target_deg,
            pull_force=args.pull_force,
            json_file=args.json,
        )
    except BenchmarkError as exc:
        raise MrrError(str(exc)) from exc


def friction_file_hint(output: Path) -> str:
    """What to tell the user about an identified params file: the driver parameter that loads it."""
    return (
        f"wrote {output}; a joint driver loads it with the parameter friction_file: "
        f"--ros-args -p friction_file:={shlex.quote(str(output.resolve()))}"
    )


def _check_output(path: Path | None) -> None:
    if path is not None and not path.parent.exists():
        raise MrrError(f"directory '{path.parent}' does not exist (for '{path}')")


def _run(
    args: argparse.Namespace,
    nominal: object | None,
    mismatch: float,
    source: str = "truth with mismatch",
    uncertainty_pct: float | None = None,
) -> object:
    from mrr_experiments.friction_experiment import (
        ExperimentConfig,
        ExperimentError,
        run_experiment,
    )
    from mrr_joint_driver.passive import PassiveTuning

    if args.trials < 1:
        raise MrrError(f"--trials must be >= 1, got {args.trials}")
    if args.noise is not None and args.noise < 0.0:
        raise MrrError(f"--noise must be >= 0 N·m, got {args.noise}")
    try:
        return run_experiment(
            ExperimentConfig(
                module=args.module,
                mismatch_pct=mismatch,
                seed=args.seed,
                trials=args.trials,
                sensor_noise=args.noise,
                nominal=nominal,
                nominal_source=source,
                tuning=PassiveTuning.for_uncertainty(
                    mismatch if uncertainty_pct is None else uncertainty_pct
                ),
            )
        )
    except ExperimentError as exc:
        raise MrrError(str(exc)) from exc


def _friction(args: argparse.Namespace) -> int:
    from mrr_experiments.friction_experiment import format_table
    from mrr_joint_driver.friction_identification import IdentificationError, load_params_yaml

    _check_output(args.json)
    _check_output(args.plot)
    if not 0.0 <= args.mismatch < 100.0:
        raise MrrError(f"--mismatch must be in [0, 100) %, got {args.mismatch}")
    nominal = None
    if args.nominal is not None and args.uncertainty is None:
        args.uncertainty = IDENTIFIED_UNCERTAINTY_PCT
    if args.nominal is not None:
        try:
            nominal = load_params_yaml(args.nominal)
        except IdentificationError as exc:
            raise MrrError(str(exc)) from exc
    result = _run(
        args,
        nominal,
        args.mismatch,
        source=f"params file {args.nominal}" if args.nominal else "truth with mismatch",
        uncertainty_pct=args.uncertainty,
    )
    print(format_table(result))
    doc = result.to_json()
    if args.nominal is not None:
        doc["nominal_source"] = str(args.nominal)
    if args.json is not None:
        args.json.write_text(json.dumps(doc, indent=2))
        print(f"wrote {args.json}")
    if args.plot is not None:
        plot_friction(result, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _identify(args: argparse.Namespace) -> int:
    from mrr_experiments.friction_experiment import (
        DIRECTIONS,
        MODULE_BENCH,
        ModuleBenchSpec,
        format_table,
        module_bench,
        nominal_model,
    )
    from mrr_joint_driver.friction_identification import (
        IdentificationError,
        identify_friction,
        write_params_yaml,
    )
    from mrr_sim.joint_friction import JointFriction, module_friction

    output = args.output or Path("results") / f"friction_{args.module}.yaml"
    output.parent.mkdir(parents=True, exist_ok=True)
    _check_output(args.json)
    _check_output(args.plot)
    if args.identification_noise < 0.0:
        raise MrrError("--identification-noise must be >= 0 N·m")
    truth = module_friction(args.module)
    spec = MODULE_BENCH[args.module]
    spec = ModuleBenchSpec(
        motor_inertia=spec.motor_inertia,
        link_inertia=spec.link_inertia,
        rated_torque=spec.rated_torque,
        sensor_noise=args.identification_noise,
        ramp_rate=spec.ramp_rate,
    )
    import numpy as np

    rng = np.random.default_rng([args.seed, 7]) if args.identification_noise > 0.0 else None
    # The driver holds its pre-identification (mismatched) nominal model; TORQUE mode ignores it.
    prior = nominal_model(truth, 15.0, args.seed)
    bench = module_bench(args.module, JointFriction(truth, rng=rng), prior, spec=spec, rng=rng)
    try:
        ident = identify_friction(bench, ripple_periods_per_rev=truth.ripple_periods_per_rev)
    except IdentificationError as exc:
        raise MrrError(f"identification failed: {exc}") from exc
    write_params_yaml(ident, output, module=args.module)

    rows = []
    print(f"Friction identification, module '{args.module}' (truth = emulator's parameters)")
    print(f"{'parameter':<34}{'identified':>12}{'truth':>12}{'error':>10}")
    for direction in DIRECTIONS:
        found = getattr(ident.params, direction)
        real = getattr(truth, direction)
        for name in ("coulomb", "static", "stribeck_velocity", "viscous"):
            f, t = getattr(found, name), getattr(real, name)
            err = 100.0 * (f - t) / t
            rows.append(
                {
                    "direction": direction,
                    "parameter": name,
                    "identified": f,
                    "truth": t,
                    "error_pct": err,
                }
            )
            print(f"{direction + ' ' + name:<34}{f:>12.4f}{t:>12.4f}{err:>9.2f}%")
    amp_f, amp_t = ident.params.ripple_amplitude, truth.ripple_amplitude
    amp_err = 100.0 * (amp_f - amp_t) / amp_t if amp_t else math.nan
    print(f"{'ripple amplitude':<34}{amp_f:>12.4f}{amp_t:>12.4f}{amp_err:>9.2f}%")
    print(friction_file_hint(output))

    result = _run(
        args,
        ident.params,
        0.0,
        source=f"identified ({output})",
        uncertainty_pct=IDENTIFIED_UNCERTAINTY_PCT,
    )
    print()
    print("Passive-mode experiment with the identified nominal model:")
    print(format_table(result))
    doc = {
        "module": args.module,
        "seed": args.seed,
        "params_file": str(output),
        "identification_noise_nm": args.identification_noise,
        "parameters": rows,
        "ripple_amplitude": {"identified": amp_f, "truth": amp_t},
        "experiment": result.to_json(),
    }
    if args.json is not None:
        args.json.write_text(json.dumps(doc, indent=2))
        print(f"wrote {args.json}")
    if args.plot is not None:
        plot_identification(ident, truth, args.plot)
        print(f"wrote {args.plot}")
    return 0


def plot_friction(result: object, path: Path) -> None:
    """Bar chart of the torque to rotate per strategy and direction, thesis values beside."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mrr_experiments.friction_experiment import THESIS_REFERENCE
    from mrr_model.friction import DIRECTIONS

    ref = THESIS_REFERENCE[result.config.module]
    strategies = list(result.config.strategies)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    for ax, direction in zip(axes, DIRECTIONS, strict=True):
        values = [result.mean_torque(s, direction) or 0.0 for s in strategies]
        bars = ax.bar(strategies, values, color=["0.5", "C0", "C1", "C2"][: len(strategies)])
        for bar, s in zip(bars, strategies, strict=True):
            red = result.reduction_pct(s, direction)
            label = f"{bar.get_height():.2f}" + (
                "" if red is None or s == "none" else f"\n-{red:.0f} %"
            )
            ax.annotate(
                label,
                (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                ha="center",
                va="bottom",
                fontsize=8,
            )
        ax.axhline(ref["none"][direction], color="k", ls="--", lw=1, label="thesis, without")
        ax.axhline(
            ref["compensated"][direction],
            color="r",
            ls=":",
            lw=1,
            label=f"thesis, with ({ref['strategy']})",
        )
        ax.set_title(f"{direction} direction")
        ax.set_ylabel("external torque to rotate the joint [N·m]")
        ax.legend(fontsize=8)
    fig.suptitle(
        f"Passive-mode friction experiment, module '{result.config.module}', mismatch "
        f"{result.config.mismatch_pct:g} %, seed {result.config.seed}"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_identification(ident: object, truth: object, path: Path) -> None:
    """Sweep points, fitted and true friction curves per direction."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from mrr_model.friction import DIRECTIONS

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, direction in zip(axes, DIRECTIONS, strict=True):
        fit = ident.fits[direction]
        speeds = np.geomspace(1e-3, 1.2, 300)
        ax.plot([p.speed for p in fit.points], [p.friction for p in fit.points], "o", label="sweep")
        found = getattr(ident.params, direction)
        real = getattr(truth, direction)
        ax.plot(speeds, [found.magnitude(v) for v in speeds], "-", label="identified (2-3)")
        ax.plot(speeds, [real.magnitude(v) for v in speeds], "--", label="truth")
        ax.set_xscale("log")
        ax.set_xlabel("speed [rad/s]")
        ax.set_ylabel("friction [N·m]")
        ax.set_title(f"{direction} direction")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
