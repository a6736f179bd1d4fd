"""Thesis 5.4.2 as the thesis did it: the joint torques along the door's arc, per waist start.

The thesis compares initial placements of the cart by the torque each joint must output while
the door opens (MATLAB elbowink3.m, Figs. 5-12..5-21): a kinematic walk along the knob's arc,
the arm's posture from the inverse kinematics at each door angle, and the force-control torque
there. This does the same on the supervisor's Pinocchio model, without ROS and without noise:

    for rho = 0 .. target: q(rho) = IK(grasp pose at rho), continued from q(rho - step);
    tau(rho) = J_b(q)^T F_b + g(q)        (5.4), (5.5), F_b = [0, -F, 0, 0, 0, 0] (5.1)

with F = M_f / r, the slow-opening pull of (5.2), unless ``--pull-force`` sets it (App. B pulls
with 40 N). The cart stands where the demo and the sweep
put it for each waist start (:func:`mrr_sim.scenario.cart_placement`), and the walk starts from
the sim's start posture there (waist at the start angle, wrist yaw at minus it,
:func:`mrr_sim.scenario.start_posture`). Each placement gets
both criteria of :mod:`mrr_supervisor.placement`, summed over the MRR joints the thesis plots
(waist, shoulder, elbow): the fluctuation (``mrr_torque_p2p_sum_nm``, each joint's peak-to-peak,
the criterion 5.4.2 names) and the size (``mrr_torque_peak_sum_nm``, each joint's largest |tau|,
what its torque plots show), and each joint's angle range beside them. The table ranks the
placements of each assembly by each criterion, best (smallest) first.

    ./mrr exec -- python src/mrr_experiments/benchmarks/placement_study.py [-o DIR]
        [--assembly NAME ...] [--waist-start-deg DEG ...] [--pull-force N] [--target-deg DEG]

(the script is this module's :func:`main`). An experiment on the sim's scene: unlike the rest
of this package it needs ``mrr_sim`` (:mod:`mrr_sim.scenario`), and nothing of the supervisor
imports it. No ROS. Prints JSON (and writes ``placement_study.json`` / ``.md`` with ``-o``).
The default assemblies are ``thesis_arm_spherical`` (the rigid spherical wrist of the thesis's
model) and ``thesis_arm`` (the DAUJ, whose +-30 deg yaw makes a walk from +-30 deg impossible:
the walk stops where the IK can no longer follow, and says so).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import mrr_description
import numpy as np
from mrr_sim.scenario import DoorCase, cart_placement, knob_pose_on_arc, start_posture
from mrr_supervisor.force_control import door_pull_wrench
from mrr_supervisor.ik import IkOptions, solve_ik
from mrr_supervisor.model import ArmModel
from mrr_supervisor.placement import CRITERIA, MRR_JOINTS, rank, ranking_text, torque_figures

PLACEMENTS = (0.0, 30.0, -30.0, 15.0, -15.0, 25.0, -25.0)
ASSEMBLIES = ("thesis_arm_spherical", "thesis_arm")


def walk(
    model: ArmModel,
    assembly: str,
    waist_start_deg: float,
    *,
    radius: float = 0.8,
    friction_moment: float = 18.0,
    knob_height: float = 1.01,
    target_deg: float = 30.0,
    step_deg: float = 0.5,
    pull_force: float | None = None,
) -> dict[str, object]:
    """One placement: the IK walk along the arc and the torques along it.

    Args:
        model: the arm's Pinocchio model (of ``assembly``).
        assembly: the assembly's name, for its start posture and the cart's placement.
        waist_start_deg: the waist's start angle T1, deg.
        radius: the knob's distance from the hinge r, m.
        friction_moment: the hinge's friction M_f, N·m.
        knob_height: the knob's height above the floor, m.
        target_deg: the door angle the walk ends at, deg.
        step_deg: the door angle between two samples, deg.
        pull_force: the body pull F of (5.1), N; None: M_f / r, the slow opening of (5.2).
    """
    case = DoorCase(radius, friction_moment, waist_start_deg)
    cart = cart_placement(case, assembly)
    start = start_posture(case, assembly)
    q = np.array([start.get(n, 0.0) for n in model.joint_names])
    pull = friction_moment / radius if pull_force is None else pull_force  # (5.2)
    wrench = door_pull_wrench(pull)
    follow = IkOptions(restarts=0)
    rows: list[tuple[float, np.ndarray, np.ndarray]] = []
    message = ""
    steps = round(target_deg / step_deg)
    for k in range(steps + 1):
        rho = math.radians(k * step_deg)
        target = knob_pose_on_arc(cart, radius, knob_height, rho)
        result = solve_ik(model, target, q, IkOptions() if k == 0 else follow)
        if not result.success:
            message = (
                f"the arm cannot follow the knob past {math.degrees(rho) - step_deg:.1f} deg: "
                f"{result.message}"
            )
            break
        q = result.q
        sample = model.evaluate(q)
        tau = sample.body_jacobian.T @ wrench + sample.gravity
        rows.append((k * step_deg, q.copy(), tau))
    names = model.joint_names
    out: dict[str, object] = {
        "assembly": assembly,
        "waist_start_deg": waist_start_deg,
        "pull_force_n": round(pull, 3),
        "door_reached_deg": rows[-1][0] if rows else None,
        "reached": bool(rows) and rows[-1][0] >= target_deg,
        "message": message,
    }
    if rows:
        qs = np.array([r[1] for r in rows])
        figures = torque_figures(names, [r[2] for r in rows])
        out["torque_p2p_nm"] = {n: round(v, 3) for n, v in figures.p2p.items()}
        out["torque_peak_nm"] = {n: round(v, 3) for n, v in figures.peak.items()}
        out.update({k: round(v, 3) for k, v in figures.sums().items()})
        ranges = {
            n: round(math.degrees(float(v)), 2)
            for n, v in zip(names, qs.max(axis=0) - qs.min(axis=0), strict=True)
        }
        out["angle_range_deg"] = ranges
        out["mrr_angle_range_sum_deg"] = round(float(sum(ranges[j] for j in MRR_JOINTS)), 2)
    return out


def rankings(results: list[dict]) -> dict[str, dict[str, list[float]]]:
    """Per assembly and criterion, its placements that reached the target, best first."""
    out: dict[str, dict[str, list[float]]] = {}
    for assembly in dict.fromkeys(e["assembly"] for e in results):
        done = [e for e in results if e["assembly"] == assembly and e["reached"]]
        out[assembly] = {
            key: rank({e["waist_start_deg"]: e[key] for e in done}) for key in CRITERIA
        }
    return out


def table(results: list[dict]) -> str:
    """The markdown table of :func:`walk` results, with each criterion's rank and ranking."""
    order = rankings(results)
    head = (
        "| assembly | waist start deg | F N | door reached deg | "
        + " | ".join(f"{j} p-p / peak N·m" for j in MRR_JOINTS)
        + " | p-p sum N·m (rank) | peak sum N·m (rank) | angle range sum deg | message |"
    )
    lines = [head, "|" + "---|" * (8 + len(MRR_JOINTS))]
    for e in results:
        p2p, peak = e.get("torque_p2p_nm", {}), e.get("torque_peak_nm", {})
        cells = " | ".join(f"{p2p.get(j, '-')} / {peak.get(j, '-')}" for j in MRR_JOINTS)
        ranks = []
        for key in CRITERIA:
            ranked = order[e["assembly"]][key]
            place = ranked.index(e["waist_start_deg"]) + 1 if e["reached"] else "-"
            ranks.append(f"{e.get(key, '-')} ({place})")
        lines.append(
            f"| {e['assembly']} | {e['waist_start_deg']:+.0f} | {e['pull_force_n']} | "
            f"{e['door_reached_deg']} | {cells} | {' | '.join(ranks)} | "
            f"{e.get('mrr_angle_range_sum_deg', '-')} | {e['message'][:90]} |"
        )
    lines.append("")
    for assembly, by_key in order.items():
        for key, ranked in by_key.items():
            text = ranking_text(ranked) if ranked else "no placement reached the target"
            lines.append(f"- {assembly}, {CRITERIA[key]}: {text}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the walks of the chosen assemblies and placements; 0, or 2 on bad input."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=None, help="directory for files")
    parser.add_argument("--assembly", nargs="+", default=list(ASSEMBLIES))
    parser.add_argument("--waist-start-deg", nargs="+", type=float, default=list(PLACEMENTS))
    parser.add_argument("--target-deg", type=float, default=30.0)
    parser.add_argument(
        "--pull-force", type=float, default=None, help="body pull F, N (default: M_f / r, (5.2))"
    )
    parser.add_argument("--step-deg", type=float, default=0.5)
    args = parser.parse_args(argv)
    if not 0.0 < args.step_deg <= args.target_deg:
        print("placement_study: --step-deg must be in (0, --target-deg]", file=sys.stderr)
        return 2
    if args.pull_force is not None and not 0.0 < args.pull_force < 1000.0:
        print("placement_study: --pull-force must be in (0, 1000) N", file=sys.stderr)
        return 2
    results = []
    try:
        for assembly in args.assembly:
            model = ArmModel(mrr_description.get_assembly(assembly).urdf())
            for w in args.waist_start_deg:
                results.append(
                    walk(
                        model,
                        assembly,
                        w,
                        target_deg=args.target_deg,
                        step_deg=args.step_deg,
                        pull_force=args.pull_force,
                    )
                )
    except mrr_description.DescriptionError as exc:
        print(f"placement_study: {exc}", file=sys.stderr)
        return 2
    ranked = {
        a: {k: [ranking_text(v)] for k, v in by.items()} for a, by in rankings(results).items()
    }
    text = json.dumps({"placement_study": results, "rankings": ranked}, indent=2)
    if args.output is not None:
        args.output.mkdir(parents=True, exist_ok=True)
        (args.output / "placement_study.json").write_text(text + "\n")
        (args.output / "placement_study.md").write_text(table(results))
    print(text)
    return 0
