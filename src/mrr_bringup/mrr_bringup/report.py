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
    knob_force_peak: Series = field(default_factory=Series)  # N, largest |F| between samples
    pull_command: Series = field(default_factory=Series)  # rows: fx, fy, fz, N
    stages: list[tuple[float, str]] = field(default_factory=list)  # (t, stage) on change
    cart: Series = field(default_factory=Series)  # rows: x, y, yaw of mrr_base in world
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


def readable_files(bag: Path) -> list[Path]:
    """The MCAP files of a bag directory (or the one file), each checked to be finalised.

    Raises:
        BagError: not a bag, or a file not finalised.
    """
    bag = Path(bag)
    files = bag_files(bag) if bag.is_dir() else [bag]
    if not files or not all(f.exists() for f in files):
        raise BagError(f"'{bag}' is not a bag directory or .mcap file")
    for f in files:
        if not is_finalised(f):
            hint = mrr_command("bag-info", "--recover", bag)
            raise BagError(f"'{f}' was not finalised; run `{hint}` first")
    return files


def load(bag: Path, progress: bool = True) -> BagData:
    """Decode the report's topics from a bag directory or .mcap file.

    Raises:
        BagError: not a bag, or not finalised (recover it first with ``mrr bag-info --recover``).
    """
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = Path(bag)
    files = readable_files(bag)
    wanted = {
        "/joint_states",
        "/sim/door",
        "/mrr/supervisor/wrench_command",
        "/mrr/supervisor/door_estimate",
        "/robot_description",
        "/mrr/supervisor/stage",
        "/sim/cart_pose",
    }
    data = BagData()
    total = 0
    starts = []
    # only the report's topics are decoded: a bag may hold channels of other encodings (the
    # transforms' protobuf, mrr_bringup.bag_frames) that the ROS 2 decoder does not read
    read: set[str] = set()
    for f in files:
        with f.open("rb") as stream:
            summary = make_reader(stream).get_summary()
        assert summary is not None and summary.statistics is not None
        stats = summary.statistics
        starts.append((stats.message_start_time, stats.message_end_time))
        for cid, ch in summary.channels.items():
            if ch.topic in wanted or _STATE_TOPIC.match(ch.topic):
                total += stats.channel_message_counts.get(cid, 0)
                read.add(ch.topic)
    t0 = min(s for s, _ in starts)
    data.duration_s = (max(e for _, e in starts) - t0) * 1e-9
    done = 0
    # redraw in place on a terminal; a few plain lines when stderr is a log file
    step = max(1, total // (200 if sys.stderr.isatty() else 4))
    for f in files:
        with f.open("rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _schema, channel, message, msg in reader.iter_decoded_messages(topics=sorted(read)):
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
                    data.knob_force_peak.t.append(t)
                    data.knob_force_peak.v.append(msg.knob_force_peak)
                elif topic == "/mrr/supervisor/door_estimate":
                    data.door_estimate.t.append(t)
                    data.door_estimate.v.append(msg.angle)
                elif topic == "/mrr/supervisor/wrench_command":
                    force = msg.wrench.force
                    data.pull_command.t.append(t)
                    data.pull_command.v.append([force.x, force.y, force.z])
                elif topic == "/mrr/supervisor/stage":
                    if not data.stages or data.stages[-1][1] != msg.data:
                        data.stages.append((t, msg.data))
                elif topic == "/sim/cart_pose":
                    p, o = msg.pose.position, msg.pose.orientation
                    yaw = math.atan2(2 * (o.w * o.z + o.x * o.y), 1 - 2 * (o.y**2 + o.z**2))
                    data.cart.t.append(t)
                    data.cart.v.append([p.x, p.y, yaw])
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


def joint_colours(names: list[str]) -> dict[str, str]:
    """A distinct colour per joint name (tab10, then tab20 beyond ten joints)."""
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if len(names) <= 10 else "tab20"]
    return {n: matplotlib.colors.to_hex(cmap(i % cmap.N)) for i, n in enumerate(names)}


def _joint_torques(data: BagData) -> dict[str, Series]:
    """Measured torque per arm joint, in joint-state order, named after the joint.

    The module states name their module; where a module drives one joint of the same name that
    is the joint's torque. Modules that drive joints together (the DAUJ's two motors) are left
    out: their joints' torques come from the group's own state (``/mrr/wrist/state``).
    """
    names = [n for n in data.joint_names if n in data.module_torque]
    if not names:  # no joint-state layout: the modules as they are
        names = sorted(data.module_torque)
    return {n: data.module_torque[n] for n in names}


def _base_to_world(data: BagData, t: FloatArray, xyz: FloatArray) -> FloatArray:
    """Points in ``mrr_base`` at times ``t`` into the world, by the cart pose then."""
    ct, cart = data.cart.arrays()
    x = np.interp(t, ct, cart[:, 0])
    y = np.interp(t, ct, cart[:, 1])
    yaw = np.interp(t, ct, np.unwrap(cart[:, 2]))
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack(
        [x + c * xyz[:, 0] - s * xyz[:, 1], y + s * xyz[:, 0] + c * xyz[:, 1], xyz[:, 2]]
    )


STAGE_COLOURS = {
    "approach": "#7f7f7f",
    "grasp": "#9467bd",
    "pull": "#2ca02c",
    "reposition": "#ff7f0e",
    "release": "#1f77b4",
}


def mark_stages(ax, stages: list[tuple[float, str]]) -> None:
    """Dotted vertical lines at the task's stage changes, labelled at the top of ``ax``.

    Labels of stages closer together than 4 % of the time axis are stacked downwards, so a
    grasp followed at once by the pull stays readable.
    """
    lo, hi = ax.get_xlim()
    span = max(hi - lo, 1e-9)
    last, level = -math.inf, 0
    for t, stage in stages:
        if stage not in STAGE_COLOURS:
            continue  # done / aborted / idle: the end of the task, not a stage
        level = level + 1 if t - last < 0.04 * span else 0
        last = t
        colour = STAGE_COLOURS[stage]
        ax.axvline(t, color=colour, ls=":", lw=1.0)
        ax.annotate(
            stage,
            (t, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(2, -2 - 44 * level),
            textcoords="offset points",
            rotation=90,
            va="top",
            fontsize=6,
            color=colour,
            bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.8},
        )
    ax.set_xlim(lo, hi)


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
    joint_torques = _joint_torques(data)
    if not joint_torques:
        p.skipped = "no /mrr/<module>/state in the bag"
    elif not have_door:
        p.skipped = "no /sim/door with a changing door angle in the bag"
    else:
        fig, ax = plt.subplots(figsize=(9.5, 4.5))
        colour = joint_colours(list(joint_torques))
        for name, series in joint_torques.items():
            t, tau = series.arrays()
            ax.plot(np.degrees(_door_at(data, t)), tau, color=colour[name], label=name)
        if kin is not None:
            t, q = data.joints.arrays()
            g = kin.gravity(q)
            door = np.degrees(_door_at(data, t))
            for j, name in enumerate(kin.gravity_joints):
                ax.plot(
                    door,
                    g[:, j],
                    "--",
                    color=colour.get(name, "black"),
                    label=f"{name}: gravity share",
                )
            p.notes.append(f"gravity share (dashed, same colour as its joint): {kin.source}")
        else:
            p.notes.append("gravity share not shown: no /joint_states in the bag")
        ax.set_xlabel("door angle (deg)")
        ax.set_ylabel("measured joint torque (N·m)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2, loc="center left", bbox_to_anchor=(1.01, 0.5))
        save(fig, p)
    plots.append(p)

    # 3. wrist-centre path with the door arc (Fig. 5-5..5-7), in the door's (world) frame
    p = Plot("wrist_centre_path", "Wrist-centre path with the door arc (Fig. 5-5..5-7)")
    if kin is None:
        p.skipped = "no /joint_states in the bag"
    else:
        t, q = data.joints.arrays()
        xyz = kin.wrist(q)
        in_world = len(data.cart.t) >= 1
        if in_world:
            xyz = _base_to_world(data, t, xyz)
        frame = "world (the door's frame: hinge axis at X = Y = 0)" if in_world else "mrr_base"
        fig = plt.figure(figsize=(12, 4.2))
        ax_xy = fig.add_subplot(1, 3, 1)
        ax_xz = fig.add_subplot(1, 3, 2)
        ax_3d = fig.add_subplot(1, 3, 3, projection="3d")
        ax_xy.plot(xyz[:, 0], xyz[:, 1], label="wrist centre")
        ax_xz.plot(xyz[:, 0], xyz[:, 2], label="wrist centre")
        ax_3d.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], label="wrist centre")
        moved = np.ptp(xyz[:, :2], axis=0).max() > 0.01 and len(xyz) >= 3
        if in_world and moved:
            cx, cy, r = fit_circle(xyz[:, :2])
            ang = np.arctan2(xyz[:, 1] - cy, xyz[:, 0] - cx)
            a = np.linspace(ang.min(), ang.max(), 100)
            arc = np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])
            z = np.full(len(a), xyz[:, 2].mean())
            ax_xy.plot(arc[:, 0], arc[:, 1], "r--", label=f"door arc (fit, r = {r:.3f} m)")
            ax_xy.plot([cx], [cy], "r+", label="fitted centre")
            ax_xy.plot([0.0], [0.0], "kx", label="hinge")
            ax_3d.plot(arc[:, 0], arc[:, 1], z, "r--")
            p.notes.append(
                f"door arc: circle fitted to the wrist-centre path in the world frame, where the "
                f"door turns about its hinge at X = Y = 0: centre ({cx:.3f}, {cy:.3f}) m, radius "
                f"{r:.3f} m (the wrist centre's distance from the hinge axis, not the knob's)"
            )
        elif not in_world:
            p.notes.append(
                "door arc not drawn: no /sim/cart_pose in the bag, and in the arm's own frame "
                "the path is no circle (the cart moves between the pulls)"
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
        p.notes.append(f"frame: {frame}; kinematics: {kin.source}")
        save(fig, p)
    plots.append(p)

    # 4. working mode timeline
    p = Plot("mode_timeline", "Working mode of each joint over time")
    if not data.module_mode:
        p.skipped = "no /mrr/<module>/state in the bag"
    else:
        modules = sorted(data.module_mode)
        fig, ax = plt.subplots(figsize=(10, 0.6 * len(modules) + 1.5))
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
        mark_stages(ax, data.stages)
        handles = [plt.Rectangle((0, 0), 1, 1, color=MODE_COLOURS[k]) for k in sorted(MODE_NAMES)]
        ax.legend(
            handles,
            [MODE_NAMES[k] for k in sorted(MODE_NAMES)],
            fontsize=7,
            loc="center left",
            bbox_to_anchor=(1.01, 0.5),
            title="mode",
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
        if data.knob_force_peak.t:
            tp, fp = data.knob_force_peak.arrays()
            ax1.plot(tp, fp, label="knob |F| peak between samples", alpha=0.6, lw=0.8)
        ax1.set(xlabel="time (s)", ylabel="force (N)")
        mark_stages(ax1, data.stages)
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
        mark_stages(ax, data.stages)
        ax.grid(True, alpha=0.3)
        save(fig, p)
    plots.append(p)
    return plots


#: The figures of a run that head its page, from summary.json: (key, label, unit).
SUMMARY_FIGURES = (
    ("success", "success", ""),
    ("strategy", "strategy", ""),
    ("door_angle_deg", "door angle reached", "deg"),
    ("target_deg", "target", "deg"),
    ("duration_s", "task duration", "s"),
    ("pull_force_n", "pull force allowed", "N"),
    ("mean_commanded_force_n", "mean commanded pull", "N"),
    ("mean_knob_force_along_pull_n", "mean knob force along the pull", "N"),
    ("peak_internal_force_n", "peak internal (orthogonal) force", "N"),
    ("internal_force_p95_n", "internal force, 95th percentile", "N"),
    ("peak_knob_force_n", "peak knob force, every physics step", "N"),
    ("grasp_peak_force_n", "peak knob force at the grasp (until the pull starts)", "N"),
    ("transition_peak_force_n", "peak knob force at the switches and the release", "N"),
    ("sensor_to_actuation_p99_ms", "sensor-to-actuation age p99", "ms"),
    ("control_rate_hz", "control rate", "Hz"),
    ("late_cycles", "late cycles", ""),
    ("latency_p50_ms", "state-to-command latency p50", "ms"),
    ("latency_p99_ms", "state-to-command latency p99", "ms"),
)


def find_summary(bag: Path, out: Path) -> tuple[dict | None, list[str]]:
    """This run's entry of the demo's summary.json and the names of all its runs.

    The demo writes ``<dir>/summary.json``, a bag per run ``<dir>/<run>/`` and a report per run
    ``<dir>/report_<run>/``; the run is the bag directory's name.
    """
    import json

    bag = Path(bag)
    bag_dir = bag if bag.is_dir() else bag.parent
    for candidate in (Path(out).parent / "summary.json", bag_dir.parent / "summary.json"):
        try:
            runs = json.loads(candidate.read_text())["runs"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        names = [Path(str(r.get("bag") or "")).parent.name for r in runs if isinstance(r, dict)]
        for run, name in zip(runs, names, strict=True):
            if name == bag_dir.name:
                return run, [n for n in names if n]
    return None, []


def _figure_value(value: object, unit: str) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if value is None:
        return "-"
    return f"{value} {unit}".strip()


def write_index(
    plots: list[Plot],
    out: Path,
    bag: Path,
    data: BagData,
    *,
    summary: dict | None = None,
    runs: list[str] | None = None,
    video: Path | None = None,
    video_note: str = "",
) -> tuple[Path, Path]:
    """Write index.html and report.md; every link is relative, so the folder can be copied."""
    bag = Path(bag)
    name = (bag if bag.is_dir() else bag.parent).name
    md = [f"# Run `{name}`", "", f"Bag: `{bag.name}`, {data.duration_s:.2f} s", ""]
    body = [
        f"<h1>Run <code>{html.escape(name)}</code></h1>",
        f"<p>Bag <code>{html.escape(bag.name)}</code>, {data.duration_s:.2f} s of recording.</p>",
    ]
    others = [r for r in runs or [] if r != name]
    if others:
        links = " · ".join(
            f'<a href="../report_{html.escape(r)}/index.html">{html.escape(r)}</a>' for r in others
        )
        body.append(f"<p class='runs'>Other runs of this demo: {links}</p>")
        md.append("Other runs: " + ", ".join(f"[{r}](../report_{r}/report.md)" for r in others))
        md.append("")
    if summary:
        rows = "".join(
            f"<tr><th>{html.escape(label)}</th><td>{html.escape(_figure_value(summary.get(k), u))}"
            "</td></tr>"
            for k, label, u in SUMMARY_FIGURES
            if k in summary
        )
        body.append(f"<table class='figures'>{rows}</table>")
        body.append("<p class='caption'>The run's figures (summary.json of the demo).</p>")
        md += [f"- {label}: {_figure_value(summary.get(k), u)}" for k, label, u in SUMMARY_FIGURES
               if k in summary]  # fmt: skip
        md.append("")
    if video is not None:
        body.append(
            f"<figure><video controls muted preload='metadata' src='{html.escape(video.name)}' "
            "width='640'></video><figcaption>The run replayed from its bag at real speed "
            "(PyBullet's offscreen renderer: joint states, cart pose, door angle; the stage and "
            f"the door angle on every frame). {html.escape(video_note)}</figcaption></figure>"
        )
        md += [f"Video: [{video.name}]({video.name})", ""]
    for p in plots:
        md.append(f"## {p.title}")
        if p.path is not None:
            md.append(f"![{p.title}]({p.path.name})")
            caption = " ".join([p.title + ".", *p.notes])
            body.append(
                f'<figure><img src="{p.path.name}" alt="{html.escape(p.title)}">'
                f"<figcaption>{html.escape(caption)}</figcaption></figure>"
            )
        else:
            md.append(f"*Skipped: {p.skipped}.*")
            body.append(
                f"<h2>{html.escape(p.title)}</h2><p><em>Skipped: {html.escape(p.skipped)}.</em></p>"
            )
        md += [f"- {note}" for note in p.notes]
        md.append("")
    md_path = out / "report.md"
    md_path.write_text("\n".join(md), encoding="utf-8")
    html_path = out / "index.html"
    html_path.write_text(
        "<!doctype html><html><head><meta charset='utf-8'>"
        f"<title>MRR run {html.escape(name)}</title><style>"
        "body{font-family:sans-serif;max-width:1100px;margin:auto;padding:0 1em;color:#222}"
        "img{max-width:100%}figure{margin:1.5em 0}figcaption,.caption{font-size:0.85em;"
        "color:#444;margin-top:0.3em}table.figures{border-collapse:collapse;font-size:0.9em}"
        "table.figures th{text-align:left;font-weight:normal;padding:1px 12px 1px 0;color:#555}"
        "table.figures td{font-weight:bold}</style></head><body>"
        + "\n".join(body)
        + "</body></html>\n",
        encoding="utf-8",
    )
    return html_path, md_path


def build_report(
    bag: Path, out: Path, progress: bool = True, video: bool = True, gif: Path | None = None
) -> list[Plot]:
    """Read the bag, make the plots, the video (and ``gif``, if given) and the index pages.

    Returns:
        The plot entries (the video, when made, is ``out/run.mp4``).
    """
    bag, out = Path(bag), Path(out)
    data = load(bag, progress=progress)
    plots = make_plots(data, out)
    movie, note = None, ""
    if video:
        from mrr_bringup.video import VideoError, render_video

        try:
            info = render_video(bag, out / "run.mp4", gif=gif)
            movie = out / "run.mp4"
            note = f"{info['frames']} frames at {info['fps']:g} fps, {info['duration_s']:.1f} s."
        except (VideoError, BagError) as exc:
            note = f"no video: {exc}"
    summary, runs = find_summary(bag, out)
    write_index(plots, out, bag, data, summary=summary, runs=runs, video=movie, video_note=note)
    return plots
