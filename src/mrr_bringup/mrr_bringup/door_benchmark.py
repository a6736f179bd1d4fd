"""``./mrr experiment doors``: the door task on randomized doors with closers (issue 25).

Each door is drawn with the seed from :data:`RANGES` (knob radius and height, pivot friction,
hinge damping, a closer's spring and preload) and its hinge side, left (the thesis's door) or
right (mirrored), with even odds, and every strategy opens it in a fresh bring-up of
the whole graph (:func:`mrr_bringup.demo.run_case`), the cart placed for it by the rule of the
demo and the sweep (:func:`mrr_sim.scenario.cart_placement`). The supervisor still knows only
the knob pose; ``position`` assumes a radius 10 % too long, as in the sweep, and is told the
hinge's side.

The goal's ``pull_force`` is the ceiling. A door whose quasi-static need, (5.2) with the closer,
F = (M_f + P + k theta_target) / r, exceeds it cannot be opened within it: the table marks it
``beyond``, and its failure is a legitimate one when the task says so (the force strategy aborts
naming the ceiling, ``DoorTaskConfig.ceiling_time``).

Writes, under the output directory: a bag per run, ``doors.json`` (``{"runs": [...]}``),
``doors.md`` and ``doors.png`` (success per strategy; internal force against radius and closer
stiffness).
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

#: The draw of issue 25, (low, high) per door parameter, uniform.
RANGES: dict[str, tuple[float, float]] = {
    "knob_radius": (0.45, 1.1),  # m
    "knob_height": (0.85, 1.15),  # m
    "friction_moment": (6.0, 30.0),  # N·m
    "viscous": (0.0, 20.0),  # N·m·s/rad
    "closer_stiffness": (0.0, 25.0),  # N·m/rad
    "closer_preload": (0.0, 10.0),  # N·m
}
#: Strategies this stack has, in the order the table lists them.
STRATEGIES = ("force", "multimode", "adaptive", "position")
#: Failures in which the host, not the strategy, stopped a run: the supervisor's own cycle ran
#: late (this 2-core machine stalls processes for 50-300 ms now and then), or a module fell
#: silent while nothing in the run cut it (the sim's physics stalled). Each is the stack's
#: safety answer, and says nothing about the strategy: such a run is tried once more, and
#: ``doors.json`` keeps the first failure (``host_failure``).
HOST_FAILURES = ("this process hung or stalled", "(module lost)")
#: The hinge sides drawn: the thesis's door and the mirrored one.
HINGE_SIDES = ("left", "right")
#: The sweep's ceiling: the goal's pull_force, N.
PULL_FORCE = 45.0
#: ``position`` assumes a radius this much too long.
RADIUS_ERROR = 0.10


class BenchmarkError(ValueError):
    """A bad argument: an unknown or unbuilt strategy, a count or target out of range."""


def draw_doors(count: int, seed: int) -> list[dict[str, Any]]:
    """``count`` doors drawn uniformly from :data:`RANGES` with ``seed`` (rounded to 0.001).

    The hinge side comes from a stream of its own (the seed's second), so the other
    parameters of a seed's doors are the ones they were before the mirrored door existed.
    """
    if count < 1:
        raise BenchmarkError(f"--count must be >= 1, got {count}")
    rng = np.random.default_rng(seed)
    sides = np.random.default_rng([seed, 1]).integers(0, 2, size=count)
    doors: list[dict[str, Any]] = [
        {name: round(float(rng.uniform(lo, hi)), 3) for name, (lo, hi) in RANGES.items()}
        for _ in range(count)
    ]
    for door, side in zip(doors, sides, strict=True):
        door["hinge_side"] = HINGE_SIDES[int(side)]
    return doors


def quasi_static_need(door: dict[str, Any], target_deg: float) -> float:
    """The pull a slow opening needs at the target, (5.2) with the closer, N.

    F = (M_f + P + k theta_target) / r: friction and the closer's moment at the target angle
    over the radius (the viscous part vanishes as the speed does).
    """
    moment = (
        door["friction_moment"]
        + door["closer_preload"]
        + door["closer_stiffness"] * math.radians(target_deg)
    )
    return moment / door["knob_radius"]


def parse_strategies(text: str) -> list[str]:
    """The comma-separated strategies, checked.

    Raises:
        BenchmarkError: an unknown one, or none.
    """
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise BenchmarkError("--strategies names none")
    for name in names:
        if name not in STRATEGIES:
            raise BenchmarkError(f"unknown strategy '{name}'; known: {', '.join(STRATEGIES)}")
    return names


def run_name(index: int, strategy: str) -> str:
    """Bag directory of a run: door number and strategy."""
    return f"door{index:02d}_{strategy}"


def door_case(door: dict[str, Any]):
    """The sim's world of one drawn door (:class:`mrr_sim.scenario.DoorCase`)."""
    from mrr_sim.scenario import DoorCase

    return DoorCase(
        knob_radius=door["knob_radius"],
        friction_moment=door["friction_moment"],
        knob_height=door["knob_height"],
        viscous=door["viscous"],
        closer_stiffness=door["closer_stiffness"],
        closer_preload=door["closer_preload"],
        hinge_side=door.get("hinge_side", "left"),
    )


def run_entry(
    index: int,
    door: dict[str, Any],
    strategy: str,
    *,
    target_deg: float,
    pull_force: float,
    entry: dict[str, Any],
) -> dict[str, Any]:
    """One run's record of ``doors.json`` from ``run_case``'s summary entry."""
    need = quasi_static_need(door, target_deg)
    out = {
        "door_index": index,
        "strategy": strategy,
        "door": dict(door),
        "target_deg": target_deg,
        "pull_force_n": pull_force,
        "quasi_static_need_n": round(need, 2),
        "within_ceiling": need <= pull_force,
        "success": bool(entry.get("success")),
        "door_angle_deg": entry.get("door_angle_deg"),
        "duration_s": entry.get("duration_s"),
        "bag": entry.get("bag"),
        "failure": None if entry.get("success") else (entry.get("message") or "no result"),
    }
    for key in (
        "mean_commanded_force_n",
        "mean_knob_force_along_pull_n",
        "along_pull_error_pct",
        "peak_internal_force_n",
        "internal_force_p95_n",
        "internal_force_pct",
        "peak_knob_force_n",
        "grasp_peak_force_n",
        "transition_peak_force_n",
    ):
        out[key] = entry.get(key)
    along = entry.get("mean_knob_force_along_pull_n")
    p95 = entry.get("internal_force_p95_n")
    out["internal_p95_pct_of_along"] = (
        round(100.0 * p95 / along, 1) if along and p95 is not None and along > 0 else None
    )
    return out


def is_host_failure(entry: dict[str, Any]) -> bool:
    """Whether a run's result says the host stopped it (:data:`HOST_FAILURES`)."""
    message = str(entry.get("message") or "")
    return not entry.get("success") and any(m in message for m in HOST_FAILURES)


def _run(spec: Any, out_dir: Path, graph: Path, *, index: int, label: str, target_deg: float,
         stream: Any) -> dict[str, Any]:  # fmt: skip
    """One run in a fresh bring-up (:func:`mrr_bringup.demo.run_case`), with its progress bar."""
    from mrr_bringup.demo import DemoError, run_case
    from mrr_bringup.progress import DoorProgress

    progress = DoorProgress(target_deg, label=label, stream=stream)
    try:
        entry, _ = run_case(spec, out_dir, graph, index=index, progress=progress)
    except DemoError as exc:
        entry = {"success": False, "message": f"the run failed: {exc}",
                 "bag": str(out_dir / spec.name)}  # fmt: skip
    finally:
        progress.close()
    return entry


def _percentile(values: Sequence[float], q: float) -> float | None:
    return round(float(np.percentile(values, q)), 1) if values else None


def summary(runs: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per strategy: successes (all, and within the ceiling), internal force, time."""
    out: dict[str, dict[str, Any]] = {}
    for strategy in dict.fromkeys(r["strategy"] for r in runs):
        rs = [r for r in runs if r["strategy"] == strategy]
        within = [r for r in rs if r["within_ceiling"]]
        ok = [r for r in rs if r["success"]]
        pct = [r["internal_p95_pct_of_along"] for r in ok if r["internal_p95_pct_of_along"]]
        times = [r["duration_s"] for r in ok if r["duration_s"] is not None]
        out[strategy] = {
            "runs": len(rs),
            "success": len(ok),
            "within_ceiling": len(within),
            "success_within_ceiling": sum(r["success"] for r in within),
            "internal_p95_pct_median": _percentile(pct, 50),
            "internal_p95_pct_p95": _percentile(pct, 95),
            "duration_s_median": round(statistics.median(times), 1) if times else None,
        }
    return out


def markdown(runs: Sequence[dict[str, Any]], seed: int) -> str:
    """The summary table and one row per run."""
    lines = [
        f"## Doors (seed {seed})",
        "",
        "| strategy | success | within the ceiling: success | internal p95, % of the "
        "along-pull force: median / p95 | time to target, median s |",
        "|---|---|---|---|---|",
    ]
    for name, s in summary(runs).items():
        lines.append(
            f"| {name} | {s['success']}/{s['runs']} | "
            f"{s['success_within_ceiling']}/{s['within_ceiling']} | "
            f"{s['internal_p95_pct_median']} / {s['internal_p95_pct_p95']} | "
            f"{s['duration_s_median']} |"
        )
    lines += [
        "",
        "| door | strategy | hinge | r m | H m | M_f N·m | c N·m·s/rad | k N·m/rad | P N·m | "
        "need N | door deg | ok | internal p95 % | knob peak N | failure |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        d = r["door"]
        lines.append(
            f"| {r['door_index']} | {r['strategy']} | {d.get('hinge_side', 'left')} | "
            f"{d['knob_radius']} | {d['knob_height']} | "
            f"{d['friction_moment']} | {d['viscous']} | {d['closer_stiffness']} | "
            f"{d['closer_preload']} | {r['quasi_static_need_n']}"
            f"{'' if r['within_ceiling'] else ' (beyond)'} | {r['door_angle_deg']} | "
            f"{'yes' if r['success'] else 'NO'} | {r['internal_p95_pct_of_along']} | "
            f"{r['peak_knob_force_n']} | {(r['failure'] or '')[:120]} |"
        )
    return "\n".join(lines) + "\n"


def plot(runs: Sequence[dict[str, Any]], path: Path) -> None:
    """Success rate per strategy; internal force against radius and closer stiffness."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stats = summary(runs)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    names = list(stats)
    axes[0].bar(names, [stats[n]["success"] / stats[n]["runs"] for n in names])
    axes[0].set_ylim(0, 1)
    axes[0].set_ylabel("success rate")
    axes[0].set_title("success per strategy (all doors drawn)")
    for name in names:
        # the successful runs, as in the summary (a refused door's few steady samples are not
        # a pull's internal force)
        ok = [
            r
            for r in runs
            if r["strategy"] == name and r["success"] and r["internal_p95_pct_of_along"]
        ]
        pct = [r["internal_p95_pct_of_along"] for r in ok]
        axes[1].scatter([r["door"]["knob_radius"] for r in ok], pct, label=name, s=14)
        axes[2].scatter([r["door"]["closer_stiffness"] for r in ok], pct, label=name, s=14)
    axes[1].set_xlabel("knob radius (m)")
    axes[2].set_xlabel("closer stiffness (N·m/rad)")
    for ax in axes[1:]:
        ax.set_ylabel("internal force p95, successful runs (% of along-pull)")
        ax.legend()
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def run_benchmark(
    out_dir: Path,
    graph_file: Path | None,
    *,
    count: int = 30,
    seed: int = 1,
    strategies: Sequence[str] = STRATEGIES,
    target_deg: float = 30.0,
    pull_force: float = PULL_FORCE,
    json_file: Path | None = None,
    echo: Any = print,
    stream: Any = None,
) -> int:
    """Draw the doors, run every strategy on each, write the tables and plots.

    Returns:
        0 when every run within its ceiling succeeded, 1 otherwise.
    """
    from mrr_bringup.demo import RunSpec, default_graph

    if not 1.0 <= target_deg <= 90.0:
        raise BenchmarkError(f"--target-deg must be in 1..90, got {target_deg}")
    graph = graph_file or default_graph()
    doors = draw_doors(count, seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs: list[dict[str, Any]] = []
    total = len(doors) * len(strategies)
    for index, door in enumerate(doors):
        for strategy in strategies:
            name = run_name(index, strategy)
            spec = RunSpec(
                name,
                strategy,
                door_case(door),
                pull_force=pull_force,
                target_deg=target_deg,
                radius_estimate=door["knob_radius"] * (1.0 + RADIUS_ERROR)
                if strategy == "position"
                else 0.0,
            )
            label = f"[doors] {len(runs) + 1}/{total} {name} "
            where = {"index": len(runs), "label": label, "target_deg": target_deg, "stream": stream}
            entry = _run(spec, out_dir, graph, **where)
            first_failure = None
            if is_host_failure(entry):
                first_failure = entry.get("message")
                echo(f"[doors] {name}: the host stopped it ({first_failure}); once more")
                spec = replace(spec, name=f"{name}_again")
                entry = _run(spec, out_dir, graph, **where)
            runs.append(
                run_entry(
                    index, door, strategy, target_deg=target_deg, pull_force=pull_force,
                    entry=entry,
                )
            )  # fmt: skip
            runs[-1]["host_failure"] = first_failure
            verdict = "ok" if runs[-1]["success"] else f"failed: {runs[-1]['failure']}"
            echo(f"[doors] {name}: {verdict}")
    data = {"seed": seed, "count": count, "ranges": RANGES, "summary": summary(runs),
            "runs": runs}  # fmt: skip
    text = json.dumps(data, indent=1)
    (out_dir / "doors.json").write_text(text)
    if json_file is not None:
        json_file.write_text(text)
    (out_dir / "doors.md").write_text(markdown(runs, seed))
    plot(runs, out_dir / "doors.png")
    echo(markdown(runs, seed))
    echo(f"[doors] wrote {out_dir / 'doors.json'}, doors.md and doors.png")
    return 0 if all(r["success"] for r in runs if r["within_ceiling"]) else 1
