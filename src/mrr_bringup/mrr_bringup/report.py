"""Experiment reports from a bag alone: the thesis's door-opening figures as PNGs + index pages.

Everything comes from the bag (so bags from real hardware work too), decoded with the schemas
the bag carries (mcap_ros2). Topics used:

* ``/joint_states`` (sensor_msgs/JointState): joint angles, rad;
* ``/mrr/<module>/state`` (mrr_msgs/ModuleState): measured torque, N·m, and working mode;
* ``/sim/door`` (mrr_msgs/DoorState): door angle, rad, and the measured knob wrench, N;
* ``/mrr/supervisor/wrench_command`` (geometry_msgs/WrenchStamped): commanded pull, tool frame, N;
* ``/mrr/supervisor/door_estimate`` (mrr_msgs/DoorState), if recorded: the supervisor's door-angle
  estimate, drawn beside the true angle;
* ``/robot_description`` (std_msgs/String), if recorded: the URDF, for exact kinematics and g(q).

Plots (thesis ch. 5): joint angles vs door angle (Fig. 5-8), joint torques vs door angle with
the gravity share (Fig. 5-9/5-11), the wrist-centre path in X-Y, X-Z and 3-D with the door arc
(Fig. 5-5..5-7), each joint's working mode over time, commanded pull force vs measured knob
force, and the door angle over time. A plot whose data is not in the bag is listed as skipped,
with the reason; nothing is made up.

Kinematics: with a recorded URDF, ``mrr_supervisor.model.ArmModel`` (Pinocchio) gives the wrist
centre and g(q). Without one, the wrist centre is the thesis's closed form p(θ), eq. (3-39), and
the gravity share the thesis's equivalent-load estimate, eqs. (5.6)-(5.9), for shoulder and
elbow; the report says which was used.
"""

from __future__ import annotations

import html
import math
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mrr_bringup.hints import mrr_command
from mrr_bringup.recorder import BagError, bag_files, is_finalised

FloatArray = NDArray[np.float64]

#: Thesis geometry (5.3.2, App. B): shoulder axis height, link lengths, m.
L0, L1, L2 = 0.620, 0.380, 0.380
#: Thesis masses (5.4.1), kg: MRR2 link, MRR2 joint, wrist tube, spherical wrist.
M_LINK, M_JOINT, M_TUBE, M_WRIST = 0.5, 1.5, 1.3, 1.2
GRAVITY = 9.80665
MODE_NAMES = {0: "OFF", 1: "POSITION", 2: "TORQUE", 3: "PASSIVE", 4: "HOMING", 5: "FAULT"}
MODE_COLOURS = {
    0: "#bbbbbb",
    1: "#1f77b4",
    2: "#ff7f0e",
    3: "#2ca02c",
    4: "#9467bd",
    5: "#d62728",
}
_STATE_TOPIC = re.compile(r"^/mrr/([A-Za-z0-9_]+)/state$")


@dataclass
class Series:
    """A time series: times in s from the bag start, values (one row per sample)."""

    t: list[float] = field(default_factory=list)
    v: list = field(default_factory=list)

    def arrays(self) -> tuple[FloatArray, FloatArray]:
        """(t, values) as numpy arrays."""
        return np.asarray(self.t, dtype=float), np.asarray(self.v, dtype=float)


@dataclass
class BagData:
    """What the report needs from a bag."""

    joint_names: list[str] = field(default_factory=list)
    joints: Series = field(default_factory=Series)  # rows: positions, rad
    module_torque: dict[str, Series] = field(default_factory=dict)  # N·m
    module_mode: dict[str, Series] = field(default_factory=dict)
    module_position: dict[str, Series] = field(default_factory=dict)  # rad
    door_angle: Series = field(default_factory=Series)  # rad
    door_estimate: Series = field(default_factory=Series)  # rad, the supervisor's estimate
    knob_force: Series = field(default_factory=Series)  # rows: fx, fy, fz, N (tool frame)
    pull_command: Series = field(default_factory=Series)  # rows: fx, fy, fz, N
    urdf: str = ""
    duration_s: float = 0.0


def _progress(done: int, total: int, width: int = 40) -> None:
    frac = done / total if total else 1.0
    bar = "#" * int(frac * width)
    end = "\r" if sys.stderr.isatty() else ""
    sys.stderr.write(f"{end}reading bag [{bar:<{width}}] {100 * frac:5.1f}% ({done}/{total})")
    if done >= total or not sys.stderr.isatty():
        sys.stderr.write("\n")
    sys.stderr.flush()


def load(bag: Path, progress: bool = True) -> BagData:
    """Decode the report's topics from a bag directory or .mcap file.

    Raises:
        BagError: not a bag, or not finalised (recover it first with ``mrr bag-info --recover``).
    """
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = Path(bag)
    files = bag_files(bag) if bag.is_dir() else [bag]
    if not files or not all(f.exists() for f in files):
        raise BagError(f"'{bag}' is not a bag directory or .mcap file")
    for f in files:
        if not is_finalised(f):
            hint = mrr_command("bag-info", "--recover", bag)
            raise BagError(f"'{f}' was not finalised; run `{hint}` first")
    wanted = {
        "/joint_states",
        "/sim/door",
        "/mrr/supervisor/wrench_command",
        "/mrr/supervisor/door_estimate",
        "/robot_description",
    }
    data = BagData()
    total = 0
    starts = []
    for f in files:
        with f.open("rb") as stream:
            summary = make_reader(stream).get_summary()
        assert summary is not None and summary.statistics is not None
        stats = summary.statistics
        starts.append((stats.message_start_time, stats.message_end_time))
        for cid, ch in summary.channels.items():
            if ch.topic in wanted or _STATE_TOPIC.match(ch.topic):
                total += stats.channel_message_counts.get(cid, 0)
    t0 = min(s for s, _ in starts)
    data.duration_s = (max(e for _, e in starts) - t0) * 1e-9
    done = 0
    # redraw in place on a terminal; a few plain lines when stderr is a log file
    step = max(1, total // (200 if sys.stderr.isatty() else 4))
    for f in files:
        with f.open("rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            topics = None  # filter per message: module topics are only known by pattern
            for _schema, channel, message, msg in reader.iter_decoded_messages(topics=topics):
                topic = channel.topic
                state = _STATE_TOPIC.match(topic)
                if topic not in wanted and not state:
                    continue
                t = (message.log_time - t0) * 1e-9
                done += 1
                if progress and (done % step == 0 or done == total):
                    _progress(done, total)
                if topic == "/joint_states":
                    names = list(msg.name)
                    if len(msg.position) != len(names):
                        continue
                    if names != data.joint_names:
                        if not set(names) > set(data.joint_names):
                            continue  # a partial or other joint set: keep the fuller layout
                        # A fuller layout than the first ones (the supervisor names a joint
                        # only once its state has come in): start over with it.
                        data.joint_names = names
                        data.joints = Series()
                    data.joints.t.append(t)
                    data.joints.v.append(list(msg.position))
                elif state:
                    module = state.group(1)
                    s = data.module_mode.setdefault(module, Series())
                    s.t.append(t)
                    s.v.append(msg.mode)
                    # A module state has one torque and position; the wrist's state has one
                    # per joint (WristState.joint_names): a series per joint, named after it.
                    names = list(getattr(msg, "joint_names", []) or [])
                    for store, value in (
                        (data.module_torque, msg.torque),
                        (data.module_position, msg.position),
                    ):
                        values = list(value) if names else [value]
                        for key, v in zip(names or [module], values, strict=False):
                            s = store.setdefault(key, Series())
                            s.t.append(t)
                            s.v.append(v)
                elif topic == "/sim/door":
                    data.door_angle.t.append(t)
                    data.door_angle.v.append(msg.angle)
                    force = msg.knob_wrench.force
                    data.knob_force.t.append(t)
                    data.knob_force.v.append([force.x, force.y, force.z])
                elif topic == "/mrr/supervisor/door_estimate":
                    data.door_estimate.t.append(t)
                    data.door_estimate.v.append(msg.angle)
                elif topic == "/mrr/supervisor/wrench_command":
                    force = msg.wrench.force
                    data.pull_command.t.append(t)
                    data.pull_command.v.append([force.x, force.y, force.z])
                elif topic == "/robot_description" and not data.urdf:
                    data.urdf = msg.data
    if progress and total and done < total:
        _progress(total, total)
    return data


# ---------------------------------------------------------------------------------------------
# Kinematics


def wrist_centre_thesis(q: FloatArray) -> FloatArray:
    """Wrist centre p(θ) in S from waist, shoulder, elbow angles (rows of q, rad), eq. (3-39), m."""
    q = np.atleast_2d(q)
    t1, t2, t3 = q[:, 0], q[:, 1], q[:, 2]
    reach = L1 * np.cos(t2) + L2 * np.cos(t2 + t3)
    return np.column_stack(
        [-np.sin(t1) * reach, np.cos(t1) * reach, L0 - L1 * np.sin(t2) - L2 * np.sin(t2 + t3)]
    )


def gravity_thesis(q: FloatArray) -> FloatArray:
    """Shoulder and elbow gravity torques by equivalent loads, eqs. (5.6)-(5.9), N·m.

    Args:
        q: rows of (waist, shoulder, elbow) angles, rad.

    Returns:
        Rows of (τ2, τ3); τ is what the joint must supply to hold the arm.
    """
    q = np.atleast_2d(q)
    c2, c23 = np.cos(q[:, 1]), np.cos(q[:, 1] + q[:, 2])
    g1, g2, g3, g4 = (m * GRAVITY for m in (M_LINK, M_JOINT, M_TUBE, M_WRIST))
    ge1 = 0.5 * g1 + g2  # eq. (5.6)
    ratio = np.divide(c23, c2, out=np.zeros_like(c2), where=np.abs(c2) > 1e-9)
    ge2 = g4 + g3 * (1 + 0.5 * ratio) / (1 + ratio)  # eq. (5.7)
    tau2 = -L1 * c2 * (ge1 + ge2)  # eq. (5.8)
    tau3 = -L2 * c23 * ge2  # eq. (5.9)
    return np.column_stack([tau2, tau3])


@dataclass
class Kinematics:
    """Wrist centre and gravity torques of joint rows, from the URDF model or the thesis."""

    source: str
    wrist: Callable[[FloatArray], FloatArray]
    gravity: Callable[[FloatArray], FloatArray]
    gravity_joints: list[str]


def _arm_indices(names: list[str]) -> list[int]:
    """Columns of waist, shoulder, elbow in the joint-state layout (by name, else the first 3)."""
    found = []
    for key in ("waist", "shoulder", "elbow"):
        idx = next((i for i, n in enumerate(names) if key in n.lower()), None)
        if idx is None:
            return [0, 1, 2]
        found.append(idx)
    return found


def kinematics_for(data: BagData) -> Kinematics:
    """The URDF model if the bag has /robot_description (and it loads), else the thesis forms."""
    names = data.joint_names
    if data.urdf:
        try:
            from mrr_supervisor.exceptions import ModelError
            from mrr_supervisor.model import ArmModel

            model = ArmModel(data.urdf)
            cols = [names.index(n) for n in model.joint_names]

            def wrist(q: FloatArray) -> FloatArray:
                pose = model.wrist_pose if model_has_wrist(model) else model.tool_pose
                return np.array([pose(row[cols])[:3, 3] for row in np.atleast_2d(q)])

            def gravity(q: FloatArray) -> FloatArray:
                return np.array([model.gravity(row[cols]) for row in np.atleast_2d(q)])

            return Kinematics(
                "robot description recorded in the bag (mrr_supervisor.model, Pinocchio)",
                wrist,
                gravity,
                list(model.joint_names),
            )
        except (ImportError, ValueError) as exc:
            reason = f"URDF model unavailable ({exc})"
        except ModelError as exc:  # type: ignore[misc]
            reason = f"URDF model unusable ({exc})"
    else:
        reason = "no /robot_description in the bag"
    cols = _arm_indices(names)
    labels = [names[i] if i < len(names) else f"joint {i + 1}" for i in cols]
    return Kinematics(
        f"thesis closed forms: p(θ) eq. (3-39), gravity eqs. (5.6)-(5.9) ({reason})",
        lambda q: wrist_centre_thesis(np.atleast_2d(q)[:, cols]),
        lambda q: gravity_thesis(np.atleast_2d(q)[:, cols]),
        labels[1:3],
    )


def model_has_wrist(model: object) -> bool:
    """True if the ArmModel found a wrist-centre frame."""
    try:
        model.wrist_pose(np.zeros(len(model.joint_names)))  # type: ignore[attr-defined]
    except Exception:
        return False
    return True


def fit_circle(xy: FloatArray) -> tuple[float, float, float]:
    """Least-squares circle through 2-D points (algebraic fit): centre x, y and radius, m."""
    x, y = xy[:, 0], xy[:, 1]
    A = np.column_stack([x, y, np.ones_like(x)])
    b = x**2 + y**2
    (a, bb, c), *_ = np.linalg.lstsq(A, b, rcond=None)
    cx, cy = a / 2, bb / 2
    return float(cx), float(cy), float(math.sqrt(max(c + cx**2 + cy**2, 0.0)))


# ---------------------------------------------------------------------------------------------
# Plots


@dataclass
class Plot:
    """A report entry: a PNG made, or skipped with a reason."""

    name: str
    title: str
    path: Path | None = None
    skipped: str = ""
    notes: list[str] = field(default_factory=list)


def _door_at(data: BagData, t: FloatArray) -> FloatArray:
    dt, dv = data.door_angle.arrays()
    return np.interp(t, dt, dv)


def _door_varies(data: BagData) -> bool:
    return len(data.door_angle.t) >= 2 and np.ptp(data.door_angle.arrays()[1]) > 1e-3


def make_plots(data: BagData, out: Path) -> list[Plot]:
    """Make every plot the data allows into ``out``; the rest are returned as skipped."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    plots: list[Plot] = []

    def save(fig, plot: Plot) -> None:
        plot.path = out / f"{plot.name}.png"
        fig.tight_layout()
        fig.savefig(plot.path, dpi=110)
        plt.close(fig)

    have_joints = len(data.joints.t) >= 2
    have_door = _door_varies(data)
    kin = kinematics_for(data) if have_joints else None

    # 1. joint angles vs door angle (Fig. 5-8)
    p = Plot("joint_angles_vs_door", "Joint angles against door angle (Fig. 5-8)")
    if not have_joints:
        p.skipped = "no /joint_states in the bag"
    elif not have_door:
        p.skipped = "no /sim/door with a changing door angle in the bag"
    else:
        t, q = data.joints.arrays()
        door = np.degrees(_door_at(data, t))
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for i, name in enumerate(data.joint_names):
            ax.plot(door, np.degrees(q[:, i]), label=name)
        ax.set_xlabel("door angle (deg)")
        ax.set_ylabel("joint angle (deg)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, p)
    plots.append(p)

    # 2. joint torques vs door angle, with the gravity share (Fig. 5-9 / 5-11)
    p = Plot("joint_torques_vs_door", "Joint torques against door angle (Fig. 5-9/5-11)")
    if not data.module_torque:
        p.skipped = "no /mrr/<module>/state in the bag"
    elif not have_door:
        p.skipped = "no /sim/door with a changing door angle in the bag"
    else:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for i, (module, series) in enumerate(sorted(data.module_torque.items())):
            t, tau = series.arrays()
            ax.plot(np.degrees(_door_at(data, t)), tau, color=colours[i % 10], label=module)
        if kin is not None:
            t, q = data.joints.arrays()
            g = kin.gravity(q)
            door = np.degrees(_door_at(data, t))
            for j, name in enumerate(kin.gravity_joints):
                module = next((m for m in data.module_torque if m in name or name in m), None)
                idx = sorted(data.module_torque).index(module) if module else j
                ax.plot(
                    door,
                    g[:, j],
                    "--",
                    color=colours[idx % 10],
                    label=f"{name}: gravity share",
                )
            p.notes.append(f"gravity share: {kin.source}")
        else:
            p.notes.append("gravity share not shown: no /joint_states in the bag")
        ax.set_xlabel("door angle (deg)")
        ax.set_ylabel("measured joint torque (N·m)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        save(fig, p)
    plots.append(p)

    # 3. wrist-centre path with the door arc (Fig. 5-5..5-7)
    p = Plot("wrist_centre_path", "Wrist-centre path with the door arc (Fig. 5-5..5-7)")
    if kin is None:
        p.skipped = "no /joint_states in the bag"
    else:
        _t, q = data.joints.arrays()
        xyz = kin.wrist(q)
        fig = plt.figure(figsize=(12, 4.2))
        ax_xy = fig.add_subplot(1, 3, 1)
        ax_xz = fig.add_subplot(1, 3, 2)
        ax_3d = fig.add_subplot(1, 3, 3, projection="3d")
        ax_xy.plot(xyz[:, 0], xyz[:, 1], label="wrist centre")
        ax_xz.plot(xyz[:, 0], xyz[:, 2], label="wrist centre")
        ax_3d.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], label="wrist centre")
        if np.ptp(xyz[:, :2], axis=0).max() > 0.01 and len(xyz) >= 3:
            cx, cy, r = fit_circle(xyz[:, :2])
            ang = np.arctan2(xyz[:, 1] - cy, xyz[:, 0] - cx)
            a = np.linspace(ang.min(), ang.max(), 100)
            arc = np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])
            z = np.full(len(a), xyz[:, 2].mean())
            ax_xy.plot(arc[:, 0], arc[:, 1], "r--", label=f"door arc (fit, r = {r:.3f} m)")
            ax_xy.plot([cx], [cy], "r+")
            ax_3d.plot(arc[:, 0], arc[:, 1], z, "r--")
            p.notes.append(
                f"door arc: circle fitted to the wrist-centre path (hinge at x = {cx:.3f} m, "
                f"y = {cy:.3f} m, radius {r:.3f} m); the bag has no door geometry"
            )
        else:
            p.notes.append("door arc not drawn: the wrist centre did not move")
        ax_xy.set(xlabel="X (m)", ylabel="Y (m)", title="X-Y (Fig. 5-7)")
        ax_xz.set(xlabel="X (m)", ylabel="Z (m)", title="X-Z (Fig. 5-6)")
        ax_3d.set(xlabel="X (m)", ylabel="Y (m)", zlabel="Z (m)", title="3-D (Fig. 5-5)")
        ax_xy.set_aspect("equal", adjustable="datalim")
        ax_xz.set_aspect("equal", adjustable="datalim")
        for ax in (ax_xy, ax_xz):
            ax.grid(True, alpha=0.3)
        ax_xy.legend(fontsize=7)
        p.notes.append(f"kinematics: {kin.source}")
        save(fig, p)
    plots.append(p)

    # 4. working mode timeline
    p = Plot("mode_timeline", "Working mode of each joint over time")
    if not data.module_mode:
        p.skipped = "no /mrr/<module>/state in the bag"
    else:
        modules = sorted(data.module_mode)
        fig, ax = plt.subplots(figsize=(9, 0.6 * len(modules) + 1.5))
        for row, module in enumerate(modules):
            t, m = data.module_mode[module].arrays()
            # one bar per run of equal modes (a bar per 250 Hz sample made matplotlib's
            # autoscaling quadratic: minutes for one run)
            modes = m.astype(int)
            starts = np.flatnonzero(np.r_[True, modes[1:] != modes[:-1]])
            ends = np.append(t[starts[1:]], t[-1])
            for start, end, mode in zip(t[starts], ends, modes[starts], strict=True):
                ax.broken_barh(
                    [(start, max(end - start, 1e-3))],
                    (row - 0.4, 0.8),
                    color=MODE_COLOURS.get(int(mode), "black"),
                )
        ax.set_yticks(range(len(modules)), modules)
        ax.set_xlabel("time (s)")
        handles = [plt.Rectangle((0, 0), 1, 1, color=MODE_COLOURS[k]) for k in sorted(MODE_NAMES)]
        ax.legend(
            handles,
            [MODE_NAMES[k] for k in sorted(MODE_NAMES)],
            ncol=6,
            fontsize=7,
            loc="upper center",
            bbox_to_anchor=(0.5, 1.25),
        )
        save(fig, p)
    plots.append(p)

    # 5. commanded pull vs measured knob force
    p = Plot("pull_force", "Commanded pull force against measured knob force")
    if not data.pull_command.t:
        p.skipped = "no /mrr/supervisor/wrench_command in the bag"
    elif not data.knob_force.t:
        p.skipped = "no /sim/door (knob wrench) in the bag"
    else:
        tc, fc = data.pull_command.arrays()
        tm, fm = data.knob_force.arrays()
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
        ax1.plot(tc, np.linalg.norm(fc, axis=1), label="commanded |F|")
        ax1.plot(tm, np.linalg.norm(fm, axis=1), label="measured knob |F|", alpha=0.8)
        ax1.set(xlabel="time (s)", ylabel="force (N)")
        ax1.grid(True, alpha=0.3)
        ax1.legend(fontsize=8)
        measured_at_cmd = np.linalg.norm(
            np.column_stack([np.interp(tc, tm, fm[:, k]) for k in range(3)]), axis=1
        )
        ax2.plot(np.linalg.norm(fc, axis=1), measured_at_cmd, ".", ms=2)
        lim = max(np.linalg.norm(fc, axis=1).max(), measured_at_cmd.max(), 1.0)
        ax2.plot([0, lim], [0, lim], "k--", lw=0.8, label="measured = commanded")
        ax2.set(xlabel="commanded |F| (N)", ylabel="measured knob |F| (N)")
        ax2.grid(True, alpha=0.3)
        ax2.legend(fontsize=8)
        save(fig, p)
    plots.append(p)

    # 6. door angle over time
    p = Plot("door_angle", "Door angle over time")
    if not data.door_angle.t:
        p.skipped = "no /sim/door in the bag"
    else:
        t, a = data.door_angle.arrays()
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(t, np.degrees(a), label="door (/sim/door)")
        if data.door_estimate.t:  # the supervisor's estimate from the tool pose, if recorded
            te, e = data.door_estimate.arrays()
            ax.plot(te, np.degrees(e), "--", label="supervisor's estimate")
            ax.legend(fontsize=8)
        ax.set(xlabel="time (s)", ylabel="door angle (deg)")
        ax.grid(True, alpha=0.3)
        save(fig, p)
    plots.append(p)
    return plots


def write_index(plots: list[Plot], out: Path, bag: Path, data: BagData) -> tuple[Path, Path]:
    """Write index.html and report.md linking the plots; returns both paths."""
    md = [f"# Experiment report: `{bag}`", "", f"Duration: {data.duration_s:.2f} s", ""]
    body = [
        f"<h1>Experiment report: {html.escape(str(bag))}</h1>",
        f"<p>Duration: {data.duration_s:.2f} s</p>",
    ]
    for p in plots:
        md.append(f"## {p.title}")
        body.append(f"<h2>{html.escape(p.title)}</h2>")
        if p.path is not None:
            md.append(f"![{p.title}]({p.path.name})")
            body.append(f'<img src="{p.path.name}" alt="{html.escape(p.title)}">')
        else:
            md.append(f"*Skipped: {p.skipped}.*")
            body.append(f"<p><em>Skipped: {html.escape(p.skipped)}.</em></p>")
        for note in p.notes:
            md.append(f"- {note}")
            body.append(f"<p>{html.escape(note)}</p>")
        md.append("")
    md_path = out / "report.md"
    md_path.write_text("\n".join(md), encoding="utf-8")
    html_path = out / "index.html"
    html_path.write_text(
        "<!doctype html><html><head><meta charset='utf-8'><title>MRR report</title>"
        "<style>body{font-family:sans-serif;max-width:1300px;margin:auto}img{max-width:100%}"
        "</style></head><body>" + "\n".join(body) + "</body></html>\n",
        encoding="utf-8",
    )
    return html_path, md_path


def build_report(bag: Path, out: Path, progress: bool = True) -> list[Plot]:
    """Read the bag, make the plots and the index pages in ``out``; returns the plot entries."""
    data = load(Path(bag), progress=progress)
    plots = make_plots(data, Path(out))
    write_index(plots, Path(out), Path(bag), data)
    return plots
