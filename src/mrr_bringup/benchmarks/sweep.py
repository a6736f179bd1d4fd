"""The door sweep: 18 runs, the position baseline, and the initial-placement study.

Every run is a fresh bring-up of the whole graph (:func:`mrr_bringup.demo.run_case`) with the
supervisor's configuration identical in all of them (``config/supervisor.yaml``); only the sim's
door (r, M_f) and the cart placement change. Run it inside the ROS environment::

    ./mrr exec -- python src/mrr_bringup/benchmarks/sweep.py -o results/sweep [--only sweep]

Outputs ``results/sweep/sweep.json`` (every run's figures) and ``results/sweep/sweep.md`` (the
tables), and prints the JSON.

Pull force. The slow-opening force is F = M_f / r (5.2); the sweep's hardest door, r = 0.6 m
with M_f = 24 N·m, needs 40 N before the hinge's viscous term, so the default 30 N of the goal
cannot open it. Every goal of the sweep gives 45 N (12.5 % above 40 N) as the most the arm may
pull with; the supervisor (``task.pull_speed``, the same in every run) pulls with the least
force up to it that keeps the knob moving at its pull speed, so the commanded force of a run is
what its door needs, found online (it knows neither r nor M_f).

Criteria: the door reaches the target in all 18 runs; in steady pulling the mean
knob force along the pull is within 15 % of the mean commanded force and the peak orthogonal
(internal) force under 20 % of it (``mrr_bringup.evaluation`` defines steady pulling). Multimode
commands no force (its ACTIVE joint runs at a set speed), so for it the table gives the forces
and no verdict. The ``position`` baseline tracks the arc of a radius 10 % too long
(r_est = 1.1 r) and reports its peak internal force beside them.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from mrr_bringup.demo import DemoError, RunSpec, default_graph, run_case
from mrr_sim.scenario import DoorCase
from mrr_supervisor.placement import placement_figures, placement_table

RADII = (0.6, 0.8, 1.0)
FRICTIONS = (12.0, 18.0, 24.0)
STRATEGIES = ("force", "multimode")
PULL_FORCE = 45.0  # N, see the module docstring
TARGET_DEG = 30.0
RADIUS_ERROR = 0.10
#: Waist start angles, deg: thesis 5.4.2's 0, +30 and -30, and +-15, +-25. The tool faces the
#: door, so the wrist yaw starts at minus the waist angle: at +-30 deg it sits on the DAUJ's
#: +-30 deg limit (thesis 6.2) and no pre-grasp pose is reachable, so +-25 deg is run beside
#: them (and the sweep's runs use -25 deg, ``mrr_sim.scenario.WAIST_START_DEG``). The thesis's
#: own model has a rigid spherical wrist; ``--config src/mrr_bringup/config/graph_spherical.yaml``
#: runs the study on that arm (``thesis_arm_spherical``: yaw and pitch each an MRR2 module over
#: +-120 deg), where +-30 deg is reachable.
PLACEMENTS = (0.0, 30.0, -30.0, 15.0, -15.0, 25.0, -25.0)


def sweep_runs() -> list[RunSpec]:
    """The 18 runs and the 3 position-baseline runs (default friction, each radius)."""
    runs = [
        RunSpec(
            f"{s}_r{r:.1f}_m{m:.0f}",
            s,
            DoorCase(knob_radius=r, friction_moment=m),
            pull_force=PULL_FORCE,
            target_deg=TARGET_DEG,
        )
        for r in RADII
        for m in FRICTIONS
        for s in STRATEGIES
    ]
    runs += [
        RunSpec(
            f"position_r{r:.1f}_m18_est{r * (1 + RADIUS_ERROR):.2f}",
            "position",
            DoorCase(knob_radius=r, friction_moment=18.0),
            pull_force=PULL_FORCE,
            target_deg=TARGET_DEG,
            radius_estimate=r * (1.0 + RADIUS_ERROR),
        )
        for r in RADII
    ]
    return runs


def placement_runs(placements: Sequence[float] = PLACEMENTS) -> list[RunSpec]:
    """Thesis 5.4.2: the force strategy from the given waist start angles, deg."""
    return [
        RunSpec(
            f"placement_waist{w:+.0f}",
            "force",
            DoorCase(knob_radius=0.8, friction_moment=18.0, waist_start_deg=w),
            pull_force=30.0,
            target_deg=TARGET_DEG,
        )
        for w in placements
    ]


def _ok(e: dict) -> tuple[bool | None, bool | None]:
    """(along the pull within 15 %, internal peak under 20 %) of the mean commanded force."""
    along, internal = e.get("mean_knob_force_along_pull_n"), e.get("peak_internal_force_n")
    f = e.get("mean_commanded_force_n") or 0.0
    if f <= 0.0:
        return None, None  # no force commanded (multimode, position)
    within = along is not None and abs(along - f) <= 0.15 * f
    low = internal is not None and internal < 0.20 * f
    return within, low


def _verdict(value: bool | None) -> str:
    return "n/a" if value is None else ("yes" if value else "no")


def table(entries: list[dict]) -> str:
    """The markdown table of the runs."""
    lines = [
        "| run | strategy | r m | M_f N·m | door deg | reached | F max N | F cmd N | F along N | "
        "internal peak / p95 N | knob peak / grasp / transitions N | rate Hz | late | "
        "latency p50/p99 ms | age p50/p99 ms | within 15 % | internal < 20 % |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in entries:
        within, low = _ok(e)
        lines.append(
            f"| {e['name']} | {e['strategy']} | {e.get('door_radius_m')} | "
            f"{e.get('pivot_friction_nm')} | {e.get('door_angle_deg')} | "
            f"{'yes' if e.get('success') else 'NO'} | {e.get('pull_force_n')} | "
            f"{e.get('mean_commanded_force_n')} | {e.get('mean_knob_force_along_pull_n')} | "
            f"{e.get('peak_internal_force_n')} / {e.get('internal_force_p95_n')} | "
            f"{e.get('peak_knob_force_n')} / {e.get('grasp_peak_force_n')} / "
            f"{e.get('transition_peak_force_n')} | "
            f"{e.get('control_rate_hz')} | {e.get('late_cycles')} | "
            f"{e.get('latency_p50_ms')}/{e.get('latency_p99_ms')} | "
            f"{e.get('sensor_to_actuation_p50_ms')}/{e.get('sensor_to_actuation_p99_ms')} | "
            f"{_verdict(within)} | {_verdict(low)} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the sweep and/or the placement study; write JSON and markdown."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=Path("results/sweep"))
    parser.add_argument("--config", type=Path, default=None, help="graph YAML")
    parser.add_argument("--only", choices=("sweep", "placement"), default=None)
    parser.add_argument("--limit", type=int, default=0, help="run only the first N runs")
    parser.add_argument(
        "--waist-start-deg",
        nargs="+",
        type=float,
        default=list(PLACEMENTS),
        help="the placement runs' waist starts, deg",
    )
    args = parser.parse_args(argv)
    graph = args.config or default_graph()
    out: Path = args.output
    out.mkdir(parents=True, exist_ok=True)
    groups = {"sweep": sweep_runs(), "placement": placement_runs(args.waist_start_deg)}
    results: dict[str, list[dict]] = {}
    index = 0
    for group, runs in groups.items():
        if args.only and group != args.only:
            continue
        selected = runs[: args.limit] if args.limit else runs
        results[group] = []
        for run in selected:
            index += 1
            print(f"[sweep] {run.name}", file=sys.stderr, flush=True)
            try:
                entry, _ = run_case(run, out / group, graph, index=index)
            except DemoError as exc:
                entry = {"name": run.name, "strategy": run.strategy, "success": False,
                         "message": str(exc), "door_radius_m": run.door.knob_radius,
                         "pivot_friction_nm": run.door.friction_moment,
                         "waist_start_deg": run.door.waist_start_deg}  # fmt: skip
            if group == "placement":
                entry.update(placement_figures(entry))
            results[group].append(entry)
            print(f"[sweep]   success={entry.get('success')} {entry.get('message', '')}",
                  file=sys.stderr, flush=True)  # fmt: skip
    md = []
    if "sweep" in results:
        md += ["## Sweep", "", table(results["sweep"]), ""]
        runs18 = [e for e in results["sweep"] if e["strategy"] != "position"]
        judged = [e for e in runs18 if _ok(e)[0] is not None]
        md.append(
            f"Reached the target: {sum(bool(e.get('success')) for e in runs18)}/{len(runs18)}; "
            f"of the {len(judged)} runs that command a force: within 15 % "
            f"{sum(bool(_ok(e)[0]) for e in judged)}, internal < 20 % "
            f"{sum(bool(_ok(e)[1]) for e in judged)}."
        )
    if "placement" in results:
        md += ["", "## Initial placement (force, r = 0.8 m, M_f = 18 N·m)", ""]
        md.append(placement_table(results["placement"]))
    (out / "sweep.json").write_text(json.dumps(results, indent=2) + "\n")
    (out / "sweep.md").write_text("\n".join(md) + "\n")
    print(json.dumps(results, indent=2))
    ok = all(e.get("success") for e in results.get("sweep", []) if e["strategy"] != "position")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
