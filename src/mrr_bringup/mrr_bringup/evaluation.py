"""How a door-opening run is judged: steady pulling, the knob-force figures, the summary entry.

Evaluation of a run, from ``/sim/door`` (the knob wrench is what the gripper applies to the
knob, in ``tool``; the pull is along -y of ``tool``):

* steady pulling: the samples of each ``pull`` stage from ``STEADY_AFTER`` s after the door
  began to move in it (its true speed above ``MOVING_SPEED_DEG``) once its joints were in the
  pull's working modes (the action feedback's ``joint_modes`` stopped changing), to the end of
  the stage. Neither the breakaway of a door at rest, while its friction holds it, nor the mode
  switch into the pull (the joints do not switch at the same instant), is steady pulling;
* ``mean_knob_force_along_pull_n``: mean of -f_y over steady pulling;
* ``mean_commanded_force_n``: mean of the commanded pull (``/mrr/supervisor/wrench_command``,
  -f_y) over the same samples; with the supervisor's ``task.pull_speed`` it is below the goal's
  ``pull_force_n``, the most it may pull with. ``along_pull_error_pct`` compares the two means;
* ``peak_internal_force_n``: the largest |(f_x, f_z)| (the knob force orthogonal to the pull
  axis) over the same samples, and ``internal_force_p95_n`` its 95th percentile;
  ``internal_force_pct`` is the peak in percent of the mean commanded force;
* ``sensor_to_actuation_{p50,p99,max}_ms``: how old the newest STATE a COMMAND was computed
  from is when the module applies it, over every COMMAND of every module of the arm during
  the run, as the modules' firmware measured it (PROTOCOL.md, COMMAND.state_reference): read
  from the cumulative histogram in the sim's last /diagnostics of the run, in 0.1 ms bins (each
  figure is its bin's upper edge); null, with ``sensor_to_actuation_note`` saying why, when the
  bag holds none;
* ``door_angle_deg``: the true door angle at the release (:func:`release_angle`; the final one
  for a run that did not get there); ``success`` needs the action to succeed and that angle to
  be within ``ANGLE_TOLERANCE_DEG`` of the target.

The live part of a run's record (``/sim/door`` and the action feedback) comes from
:class:`mrr_bringup.evaluator_node.RunEvaluator`; the commanded pull and the joint torques are
read from the run's bag once it is closed (:func:`read_bag_series`). No rclpy here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from mrr_supervisor.placement import torque_figures

from mrr_bringup.mode_switches import switch_figures

if TYPE_CHECKING:
    from mrr_bringup.demo import RunSpec

#: Samples of the pull stage this long after the door began to move in it are steady, s.
STEADY_AFTER = 1.0
#: The door counts as moving above this true speed, deg/s.
MOVING_SPEED_DEG = 1.0
#: The true door angle may fall this short of the target for a run to count as reaching it, deg.
ANGLE_TOLERANCE_DEG = 1.0


@dataclass
class RunRecord:
    """What the evaluator saw during one run.

    Every time is on the graph's clock (sim time, s), from the stamps the publishers put on
    their messages: when a message reached the evaluator does not matter.
    """

    door: list[tuple[float, ...]] = field(default_factory=list)
    # (sim time s, angle rad, fx, fy, fz, velocity rad/s) of /sim/door
    commands: list[tuple[float, float]] = field(default_factory=list)
    # (time, commanded pull along -y of tool N) of /mrr/supervisor/wrench_command
    stage_changes: list[tuple[float, str]] = field(default_factory=list)  # (time, stage)
    # (time, joint modes) of the action feedback, each time the modes change
    mode_changes: list[tuple[float, tuple[int, ...]]] = field(default_factory=list)
    efforts: list[tuple[float, list[float]]] = field(default_factory=list)  # (time, tau)
    # (time, largest |knob force| over the physics steps since the previous sample N)
    knob_force_peaks: list[tuple[float, float]] = field(default_factory=list)
    joint_names: list[str] = field(default_factory=list)
    # (time, positions rad) of /sim/joint_states, the sim's truth (only when followed)
    joint_truth: list[tuple[float, tuple[float, ...]]] = field(default_factory=list)
    joint_truth_names: list[str] = field(default_factory=list)


#: A transition's knob force is read over this long after the stage change that begins it, s.
TRANSITION_WINDOW_S = 0.5
#: The stages whose start is a transition of the contact: the pull's onsets (the first, and
#: after each repositioning), each repositioning (PASSIVE and back) and the release.
TRANSITION_STAGES = frozenset({"pull", "reposition", "release", "done"})


def release_angle(record: RunRecord) -> float | None:
    """The true door angle when the task let go of the knob, rad; None without a release.

    The door sample at the task's stage change to ``release``: the arm still holds the knob
    then, and the gripper opens after it. A door whose closer beats its friction swings shut
    once let go, as a real one does, so its angle at the end of the run says nothing about
    what the task reached (seed 1's door 29 read 18.5 deg at the end, 30 at the release).
    """
    start = next((t for t, stage in record.stage_changes if stage == "release"), None)
    if start is None:
        return None
    before = [row for row in record.door if row[0] <= start]
    return float(before[-1][1]) if before else None


def contact_peaks(
    knob_force_peaks: Sequence[tuple[float, float]],
    stage_changes: Sequence[tuple[float, str]],
) -> dict[str, float | None]:
    """The largest knob force at the grasp and at the transitions (issue 23), N.

    ``grasp_peak_force_n``: from the start of the ``grasp`` stage (the gripper closes) until the
    first ``pull`` begins. ``transition_peak_force_n``: within :data:`TRANSITION_WINDOW_S` after
    each stage change into one of :data:`TRANSITION_STAGES` from the first pull on. None where
    the run has no such stage or no sample in it.

    Args:
        knob_force_peaks: (time, largest |knob force| since the previous sample) of
            ``/sim/door`` (``DoorState.knob_force_peak``), s and N.
        stage_changes: (time, stage) of the task, on the same clock.
    """
    grasp_start = next((t for t, stage in stage_changes if stage == "grasp"), None)
    first_pull = next((t for t, stage in stage_changes if stage == "pull"), None)
    grasp = None
    if grasp_start is not None:
        end = first_pull if first_pull is not None else math.inf
        grasp = max((f for t, f in knob_force_peaks if grasp_start <= t < end), default=None)
    windows = [
        (t, t + TRANSITION_WINDOW_S)
        for t, stage in stage_changes
        if stage in TRANSITION_STAGES and first_pull is not None and t >= first_pull
    ]
    transition = max(
        (f for t, f in knob_force_peaks if any(a <= t <= b for a, b in windows)), default=None
    )
    return {"grasp_peak_force_n": grasp, "transition_peak_force_n": transition}


def steady_mask(
    times: np.ndarray,
    stage_changes: Sequence[tuple[float, str]],
    door_times: np.ndarray,
    door_speed: np.ndarray,
    mode_changes: Sequence[tuple[float, tuple[int, ...]]],
) -> np.ndarray:
    """Which sample times fall in steady pulling (see the module docstring).

    Args:
        times: the samples' times, s (all times on one clock: the graph's).
        stage_changes: (time, stage) of the task.
        door_times: times of the door's speed samples, s.
        door_speed: the door's true speed at ``door_times``, rad/s.
        mode_changes: (time, joint modes) each time the joint modes changed.
    """
    mask = np.zeros(len(times), dtype=bool)
    moving_speed = math.radians(MOVING_SPEED_DEG)
    for k, (t0, stage) in enumerate(stage_changes):
        if stage != "pull":
            continue
        t1 = stage_changes[k + 1][0] if k + 1 < len(stage_changes) else math.inf
        # the pull is engaged when its joints took the modes it ends with
        switched = [w for w, _ in mode_changes if t0 <= w < t1]
        engaged = max(switched, default=t0)
        moving = (door_times >= engaged) & (door_times < t1) & (np.abs(door_speed) > moving_speed)
        if not moving.any():
            continue  # the door never moved in this pull: nothing steady in it
        mask |= (times >= float(door_times[moving][0]) + STEADY_AFTER) & (times < t1)
    return mask


def evaluate(record: RunRecord, pull_force: float) -> dict[str, float]:
    """Knob-force figures of the steady pull (see the module docstring)."""
    out = {
        "mean_knob_force_along_pull_n": float("nan"),
        "peak_internal_force_n": float("nan"),
        "steady_samples": 0,
    }
    if not record.door:
        return out
    d = np.array(record.door)
    door_t, door_speed = d[:, 0], d[:, 5]
    mask = steady_mask(door_t, record.stage_changes, door_t, door_speed, record.mode_changes)
    out["steady_samples"] = int(mask.sum())
    if mask.any():
        along = -d[mask, 3]
        internal = np.hypot(d[mask, 2], d[mask, 4])
        commanded = float("nan")  # multimode and position command no force
        if record.commands:
            c = np.array(record.commands)
            mean = float(np.interp(door_t[mask], c[:, 0], c[:, 1]).mean())
            if mean > 0.0:
                commanded = mean
        out["mean_commanded_force_n"] = commanded
        out["mean_knob_force_along_pull_n"] = float(along.mean())
        out["peak_internal_force_n"] = float(internal.max())
        out["internal_force_p95_n"] = float(np.percentile(internal, 95))
        if commanded > 0.0:
            out["along_pull_error_pct"] = float(100.0 * (along.mean() - commanded) / commanded)
            out["internal_force_pct"] = float(100.0 * internal.max() / commanded)
    if record.efforts:
        t = np.array([w for w, _ in record.efforts])
        tau = np.array([e for _, e in record.efforts])
        m = steady_mask(t, record.stage_changes, door_t, door_speed, record.mode_changes)
        if m.any():
            # thesis 5.4.2's two placement criteria, per joint (mrr_supervisor.placement)
            try:
                torques = torque_figures(record.joint_names, tau[m])
            except ValueError as err:  # a non-finite effort in the bag: report, don't guess
                out["torque_figures_error"] = str(err)
            else:
                out["torque_fluctuation_nm"] = torques.p2p
                out["torque_peak_nm"] = torques.peak
                out["torque_std_nm"] = torques.std
    return out


def read_bag_series(
    bag: Path,
) -> tuple[list[tuple[float, float]], list[tuple[float, list[float]]], list[str]]:
    """The commanded pull and the arm's joint torques of a run, from its bag.

    Args:
        bag: the run's bag directory (finalised).

    Returns:
        ``(commands, efforts, joint_names)`` as :class:`RunRecord` holds them, at the
        supervisor's header stamps (sim time): (time, -f_y of
        ``/mrr/supervisor/wrench_command``), and (time, efforts) of each ``/joint_states``
        naming the six arm joints, with their names. Empty without a bag (a graph without the
        recorder): the figures that need them are then left out of the summary.
    """
    from mrr_bringup.recorder import decoded_messages

    commands: list[tuple[float, float]] = []
    efforts: list[tuple[float, list[float]]] = []
    names: list[str] = []
    for topic, msg in decoded_messages(bag, ["/joint_states", "/mrr/supervisor/wrench_command"]):
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if topic == "/joint_states":
            if len(msg.name) == 6 and len(msg.effort) == 6:
                names = list(msg.name)
                efforts.append((t, list(msg.effort)))
        else:
            commands.append((t, -msg.wrench.force.y))
    commands.sort()
    efforts.sort(key=lambda e: e[0])
    return commands, efforts, names


#: The sim's /diagnostics status that carries the modules' sensor-to-actuation ages.
SIM_DIAGNOSTICS = "mrr_sim: physics"
SENSOR_TO_ACTUATION_KEYS = (
    "sensor_to_actuation_p50_ms",
    "sensor_to_actuation_p99_ms",
    "sensor_to_actuation_max_ms",
)


def sensor_to_actuation_from_values(
    values: Sequence[dict[str, str]],
) -> tuple[dict[str, float | None], str]:
    """A run's sensor-to-actuation figures from the sim's /diagnostics values, in time order.

    The sim publishes, once a second, the histogram of every age its modules' firmware
    measured since the modules were built (``sensor_to_actuation_histogram``, cumulative, all
    modules). The last one of the run holds the run's ages up to its last second. Should the
    counts fall from one message to the next (the sim reset its modules), the ages since the
    reset are taken, from the last message alone.

    Returns:
        ({key: ms or None} for :data:`SENSOR_TO_ACTUATION_KEYS` and
        ``sensor_to_actuation_samples``, a note: "" or why the figures are null).
    """
    from mrr_sim.module_firmware import histogram_figures, parse_histogram

    empty: dict[str, float | None] = dict.fromkeys(SENSOR_TO_ACTUATION_KEYS)
    empty["sensor_to_actuation_samples"] = 0
    carrying = [v for v in values if "sensor_to_actuation_histogram" in v]
    if not carrying:
        return empty, (
            "no sensor_to_actuation_histogram in the sim's /diagnostics of the run (no "
            "/diagnostics in the bag, or a sim that does not measure it)"
        )
    last = carrying[-1]
    try:
        counts = parse_histogram(last["sensor_to_actuation_histogram"])
        bin_ms = float(last.get("sensor_to_actuation_bin_ms", "0.1"))
    except ValueError as exc:
        return empty, f"unreadable sensor_to_actuation_histogram: {exc}"
    figures = histogram_figures(counts, bin_ms * 1e-3)
    if not figures["sensor_to_actuation_samples"]:
        return empty, "the modules applied no COMMAND that named a STATE"
    out: dict[str, float | None] = {
        key: round_figure(figures[key]) for key in SENSOR_TO_ACTUATION_KEYS
    }
    out["sensor_to_actuation_samples"] = int(figures["sensor_to_actuation_samples"])
    return out, ""


def read_sensor_to_actuation(bag: Path) -> tuple[dict[str, float | None], str]:
    """:func:`sensor_to_actuation_from_values` of the sim's /diagnostics in a run's bag."""
    from mrr_bringup.recorder import decoded_messages

    values: list[tuple[float, dict[str, str]]] = []
    for _topic, msg in decoded_messages(bag, ["/diagnostics"]):
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        for status in msg.status:
            if status.name == SIM_DIAGNOSTICS:
                values.append((t, {kv.key: kv.value for kv in status.values}))
    values.sort(key=lambda item: item[0])
    return sensor_to_actuation_from_values([v for _, v in values])


def run_entry(
    run: RunSpec,
    record: RunRecord,
    *,
    result: Any,
    angle: float | None,
    bag_dir: Path,
    started: float,
    codes: Any,
) -> dict[str, Any]:
    """The summary entry of one run (the keys of ``summary.json``, plus diagnostics).

    Args:
        run: the run's spec.
        record: what the evaluator saw, with the bag's series read in.
        result: the ``OpenDoor`` action's result; None when none came (its server died
            during the goal: the entry says so, and the result's figures are None).
        angle: the true door angle the run reached, rad: at the release
            (:func:`release_angle`), or the final one for a run that did not get there
            (None: no ``/sim/door`` sample came).
        bag_dir: the run's bag directory.
        started: when the run began, ``time.monotonic()`` s.
        codes: the graph's exit codes.
    """
    figures = evaluate(record, run.pull_force)
    # sensor-to-actuation age as the modules' firmware measured it (the sim's /diagnostics)
    ages, ages_note = read_sensor_to_actuation(bag_dir)
    if ages_note:
        ages["sensor_to_actuation_note"] = ages_note
    door_deg = math.degrees(angle) if angle is not None else float("nan")
    reached = door_deg >= run.target_deg - ANGLE_TOLERANCE_DEG
    told = _result_fields(result, reached)
    entry: dict[str, Any] = {
        "name": run.name,
        "strategy": run.strategy,
        "door_radius_m": run.door.knob_radius,
        "pivot_friction_nm": run.door.friction_moment,
        "target_deg": run.target_deg,
        "door_angle_deg": round(door_deg, 2),
        **told,
        "bag": str(bag_dir),
        "pull_force_n": run.pull_force,
        "mean_commanded_force_n": round_figure(figures.get("mean_commanded_force_n")),
        "mean_knob_force_along_pull_n": round_figure(figures["mean_knob_force_along_pull_n"]),
        "peak_internal_force_n": round_figure(figures["peak_internal_force_n"]),
        "internal_force_p95_n": round_figure(figures.get("internal_force_p95_n")),
        **ages,
        "waist_start_deg": run.door.waist_start_deg,
        "radius_estimate_m": run.radius_estimate,
        "steady_samples": figures["steady_samples"],
        # the largest knob force of the whole run, every physics step (DoorState.knob_force_peak)
        "peak_knob_force_n": round_figure(
            max((peak for _, peak in record.knob_force_peaks), default=None)
        ),
        **{
            key: round_figure(value)
            for key, value in contact_peaks(record.knob_force_peaks, record.stage_changes).items()
        },
        "wall_time_s": round(time.monotonic() - started, 1),
        "exit_codes": codes,
        # the task's stages as the action feedback reported them: (sim time s, stage)
        "stage_changes": [[round(t, 3), stage] for t, stage in record.stage_changes],
    }
    for key in ("along_pull_error_pct", "internal_force_pct"):
        if key in figures:
            entry[key] = round_figure(figures[key])
    # how at once each group of joints switched mode (mrr_bringup.mode_switches)
    entry.update(switch_figures(bag_dir))
    for key in ("torque_fluctuation_nm", "torque_peak_nm", "torque_std_nm"):
        if key in figures:
            entry[key] = {k: round_figure(v) for k, v in figures[key].items()}
    return entry


def _result_fields(result: Any, reached: bool) -> dict[str, Any]:
    """The entry's fields the action result gives.

    None for each (and :data:`NO_RESULT_MESSAGE`) when no result came.
    """
    if result is None:
        keys = ("duration_s", "control_rate_hz", "late_cycles", "cycles", "latency_p50_ms",
                "latency_p99_ms", "estimated_angle_deg")  # fmt: skip
        return {"success": False, **dict.fromkeys(keys), "message": NO_RESULT_MESSAGE,
                "failed_module": ""}  # fmt: skip
    return {
        "success": bool(result.success and reached),
        "duration_s": round(float(result.duration), 2),
        "control_rate_hz": round(float(result.control_rate_hz), 1),
        "late_cycles": int(result.late_cycles),
        "cycles": int(result.cycles),
        "latency_p50_ms": round(float(result.latency_p50_ms), 3),
        "latency_p99_ms": round(float(result.latency_p99_ms), 3),
        "estimated_angle_deg": round(math.degrees(result.angle_reached), 2),
        "message": result.message,
        "failed_module": result.failed_module,
    }


#: The message of a run whose goal got no result.
NO_RESULT_MESSAGE = "no result: the open_door server went away during the goal"


def round_figure(value: float | None, digits: int = 3) -> float | None:
    """``value`` rounded to ``digits``, or None when it is None or not finite (JSON has no NaN)."""
    return None if value is None or not math.isfinite(value) else round(float(value), digits)


#: The fields of a run in summary.json, in this order.
SUMMARY_FIELDS = (
    "strategy",
    "door_radius_m",
    "pivot_friction_nm",
    "target_deg",
    "door_angle_deg",
    "success",
    "duration_s",
    "bag",
    "pull_force_n",
    "mean_commanded_force_n",
    "mean_knob_force_along_pull_n",
    "peak_internal_force_n",
    "internal_force_p95_n",
    "control_rate_hz",
    "late_cycles",
    "latency_p50_ms",
    "latency_p99_ms",
    "sensor_to_actuation_p50_ms",
    "sensor_to_actuation_p99_ms",
    "sensor_to_actuation_max_ms",
    "sensor_to_actuation_samples",
    "sensor_to_actuation_note",
    "peak_knob_force_n",
    "grasp_peak_force_n",
    "transition_peak_force_n",
    "mode_switches",
    "mode_switch_spread_max_ms",
    "firmware_switch_spread_max_ms",
)


def one_line(e: dict[str, Any]) -> str:
    """The one-line summary of a run's entry that ``./mrr demo`` prints."""
    if "door_angle_deg" not in e:
        return f"{e['strategy']}: FAILED: {e.get('message', '')}"
    verdict = "reached" if e["success"] else "did NOT reach"
    return (
        f"{e['strategy']}: door {e['door_angle_deg']} deg ({verdict} {e['target_deg']} deg) in "
        f"{e['duration_s']} s; knob force along the pull {e['mean_knob_force_along_pull_n']} N "
        + (
            f"(commanded {e['mean_commanded_force_n']} N of at most {e['pull_force_n']} N), "
            if e.get("mean_commanded_force_n") is not None
            else "(no force commanded), "
        )
        + f"internal peak/p95 {e['peak_internal_force_n']}/{e.get('internal_force_p95_n')} N; "
        + f"knob peak {e.get('peak_knob_force_n')} N (grasp {e.get('grasp_peak_force_n')}, "
        + f"transitions {e.get('transition_peak_force_n')}); "
        f"{e['control_rate_hz']} Hz, {e['late_cycles']} late cycles, latency p50/p99 "
        f"{e['latency_p50_ms']}/{e['latency_p99_ms']} ms"
        + ("" if e["success"] else f"; {e.get('message', '')}")
    )
