"""``mrr state [MODULE ...]``: a live table of every module's state (``--once``: one table).

One row per joint: each driver's ``/mrr/<module>/state`` (ModuleState) and the wrist node's
``/mrr/wrist/state`` (WristState), whose two joints ``wrist_yaw`` and ``wrist_pitch`` get a row
each. Columns: working mode, the firmware's mode, position (rad), velocity (rad/s), measured
torque and torque command (N·m), status flags by name, the fault with its message, and how old
the newest state is (a driver that went silent shows ``stale``).
"""

from __future__ import annotations

import argparse
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from mrr_bringup.exceptions import MrrError

#: A state older than this is shown as stale, s (the drivers publish at 250 Hz).
STALE_AFTER = 1.0
#: The set of state topics counts as complete once it has not grown for this long, s.
STABLE_FOR = 1.0
#: The joints of a wrist node's WristState, in the message's order.
WRIST_JOINTS = ("wrist_yaw", "wrist_pitch")
HEADER = (
    "joint", "mode", "fw mode", "pos rad", "vel rad/s", "torque N·m", "cmd N·m", "flags",
    "fault", "age",
)  # fmt: skip


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``state`` command."""
    parser = subparsers.add_parser(
        "state",
        help="a live table of every module's state (--once: print one and exit)",
        description="Show mode, firmware mode, position, velocity, torque, torque command, "
        "status flags and fault of every module (or of the MODULEs given) and of the wrist "
        "node's joints, refreshed live; Ctrl-C stops it.",
    )
    parser.add_argument(
        "modules",
        nargs="*",
        metavar="MODULE",
        help="shoulder, /mrr/shoulder or mrr/shoulder; wrist (both wrist joints), wrist_yaw",
    )
    parser.add_argument("--once", action="store_true", help="print one table and exit")
    parser.add_argument(
        "--timeout", type=float, default=5.0, help="seconds to wait for the modules' states"
    )
    parser.add_argument("--rate", type=float, default=4.0, help="refreshes per second (live)")
    parser.set_defaults(func=_state)


# ------------------------------------------------------------------------------ pure part
@dataclass(frozen=True)
class JointRow:
    """One joint's state as the table shows it (SI units)."""

    joint: str
    node: str
    mode: int
    firmware_mode: str
    position: float
    velocity: float
    torque: float
    torque_command: float
    status: int
    fault_code: int
    fault_message: str
    received: float  # monotonic time the state arrived, s


def constants(msg_type: Any, prefix: str) -> dict[int, str]:
    """``{value: name}`` of a message's ``PREFIX_*`` constants, names lower case without prefix."""
    return {
        int(getattr(msg_type, name)): name[len(prefix) :].lower()
        for name in dir(msg_type)
        if name.startswith(prefix) and name.isupper()
    }


def rows_from_module_state(
    node: str, msg: Any, received: float, modes: Mapping[int, str]
) -> list[JointRow]:
    """The row of a driver's ModuleState (``module`` names the joint)."""
    return [
        JointRow(
            joint=msg.module or node, node=node, mode=int(msg.mode),
            firmware_mode=modes.get(int(msg.firmware_mode), str(msg.firmware_mode)),
            position=float(msg.position), velocity=float(msg.velocity),
            torque=float(msg.torque), torque_command=float(msg.torque_command),
            status=int(msg.status), fault_code=int(msg.fault_code),
            fault_message=str(msg.fault_message), received=received,
        )
    ]  # fmt: skip


def rows_from_wrist_state(
    node: str, msg: Any, received: float, modes: Mapping[int, str]
) -> list[JointRow]:
    """The two rows of a wrist node's WristState; the firmware mode is its two motors'."""
    motors = "/".join(modes.get(int(m.firmware_mode), str(m.firmware_mode)) for m in msg.motors)
    names = [str(n) for n in msg.joint_names] if any(msg.joint_names) else list(WRIST_JOINTS)
    return [
        JointRow(
            joint=names[i], node=node, mode=int(msg.mode), firmware_mode=motors,
            position=float(msg.position[i]), velocity=float(msg.velocity[i]),
            torque=float(msg.torque[i]), torque_command=float(msg.torque_command[i]),
            status=int(msg.status), fault_code=int(msg.fault_code),
            fault_message=str(msg.fault_message), received=received,
        )
        for i in range(2)
    ]  # fmt: skip


def flag_names(status: int, flags: Mapping[int, str]) -> str:
    """The names of the bits set in ``status`` (``brake_engaged,homed``), ``-`` for none."""
    names = [name for bit, name in sorted(flags.items()) if status & bit]
    unknown = status & ~sum(flags)
    if unknown:
        names.append(f"0x{unknown:x}")
    return ",".join(names) or "-"


def cells(
    row: JointRow,
    now: float,
    modes: Mapping[int, str],
    flags: Mapping[int, str],
    faults: Mapping[int, str],
) -> list[str]:
    """The table cells of one row, in :data:`HEADER` order."""
    age = now - row.received
    fault = "-"
    if row.fault_code:
        fault = faults.get(row.fault_code, str(row.fault_code))
        if row.fault_message:
            fault += f": {row.fault_message}"
    return [
        row.joint,
        modes.get(row.mode, str(row.mode)),
        row.firmware_mode,
        f"{row.position:+.4f}",
        f"{row.velocity:+.4f}",
        f"{row.torque:+.3f}",
        f"{row.torque_command:+.3f}",
        flag_names(row.status, flags),
        fault,
        "stale" if age > STALE_AFTER else f"{age:.2f} s",
    ]


def select(rows: Sequence[JointRow], wanted: Iterable[str]) -> list[JointRow]:
    """The rows of the wanted joints or nodes (all when none is given), in the rows' order.

    Raises:
        UnknownModule: a wanted name matches no row (the message lists the joints there are).
    """
    from mrr_bringup.node_names import UnknownModule

    wanted = list(wanted)
    if not wanted:
        return list(rows)
    known = {r.joint for r in rows} | {r.node for r in rows}
    for name in wanted:
        if name not in known:
            raise UnknownModule(name, "is not running", sorted({r.joint for r in rows}))
    return [r for r in rows if r.joint in wanted or r.node in wanted]


def order_key(joint_order: Sequence[str]):
    """Sort key: the arm's order base to tip where known, then by name."""
    rank = {name: i for i, name in enumerate(joint_order)}
    return lambda row: (rank.get(row.joint, len(rank)), row.joint)


# ------------------------------------------------------------------------------ ROS part
class _StateWatch:
    """Subscribes to every ``/mrr/*/state`` of a ModuleState or WristState type as it appears."""

    MODULE_TYPE = "mrr_msgs/msg/ModuleState"
    WRIST_TYPE = "mrr_msgs/msg/WristState"

    def __init__(self, cli) -> None:
        from mrr_msgs.msg import ModuleState, WristState

        self.cli = cli
        self.types = {self.MODULE_TYPE: ModuleState, self.WRIST_TYPE: WristState}
        self.modes = constants(ModuleState, "MODE_")
        self.flags = constants(ModuleState, "STATUS_")
        self.faults = constants(ModuleState, "FAULT_")
        self._rows: dict[str, list[JointRow]] = {}
        self._subscribed: set[str] = set()
        self._lock = threading.Lock()

    def discover(self) -> None:
        """Subscribe to state topics that appeared since the last call."""
        from rclpy.qos import qos_profile_sensor_data

        for topic, types in self.cli.node.get_topic_names_and_types():
            parts = topic.strip("/").split("/")
            if topic in self._subscribed or len(parts) != 3 or parts[0] != "mrr":
                continue
            if parts[2] != "state" or not set(types) & set(self.types):
                continue
            type_name = self.MODULE_TYPE if self.MODULE_TYPE in types else self.WRIST_TYPE
            convert = (
                rows_from_module_state if type_name == self.MODULE_TYPE else rows_from_wrist_state
            )
            self.cli.node.create_subscription(
                self.types[type_name], topic,
                lambda msg, node=parts[1], convert=convert: self._store(node, convert, msg),
                qos_profile_sensor_data,
            )  # fmt: skip
            self._subscribed.add(topic)

    def _store(self, node: str, convert, msg) -> None:
        rows = convert(node, msg, time.monotonic(), self.modes)
        with self._lock:
            self._rows[node] = rows

    def nodes(self) -> int:
        return len(self._subscribed)

    def heard(self) -> int:
        with self._lock:
            return len(self._rows)

    def rows(self) -> list[JointRow]:
        with self._lock:
            return [row for rows in self._rows.values() for row in rows]

    def table_cells(self, wanted: Sequence[str], joint_order: Sequence[str]) -> list[list[str]]:
        now = time.monotonic()
        rows = sorted(select(self.rows(), wanted), key=order_key(joint_order))
        return [cells(r, now, self.modes, self.flags, self.faults) for r in rows]


def _joint_order() -> list[str]:
    """The default arm's joints base to tip, for the table's order (empty when unavailable)."""
    try:
        import mrr_description
        from mrr_description.exceptions import DescriptionError
    except ImportError:
        return []
    try:
        arm = mrr_description.get_assembly()
    except DescriptionError:  # only the order of the rows depends on it
        return []
    joints = list(arm.joint_names)  # base to tip, then the motor modules of a group joint
    return joints + [m for m in arm.can_module_names if m not in joints]


def _wanted(names: Sequence[str]) -> list[str]:
    from mrr_bringup.node_names import module_name

    return [module_name(n) for n in names]


def _state(args: argparse.Namespace) -> int:
    from mrr_bringup.ros_client import CliNode
    from mrr_bringup.topic_tools import format_columns

    wanted = _wanted(args.modules)
    order = _joint_order()
    with CliNode("mrr_state") as cli:
        watch = _StateWatch(cli)
        deadline = time.monotonic() + args.timeout
        # Discovery brings the nodes in over a moment, one process after another: wait until
        # no new state topic has appeared for STABLE_FOR s and every one has been heard.
        start = changed = time.monotonic()
        while time.monotonic() < deadline:
            before = watch.nodes()
            watch.discover()
            now = time.monotonic()
            if watch.nodes() != before:
                changed = now
            settled = now - start > 1.0 and now - changed > STABLE_FOR
            if watch.nodes() and watch.heard() >= watch.nodes() and settled:
                break
            time.sleep(0.1)
        if not watch.heard():
            raise MrrError(
                "no module states on /mrr/*/state (is `./mrr bringup` running in this domain?)"
            )
        if args.once:
            print(format_columns(HEADER, watch.table_cells(wanted, order)))
            return 0
        return _live(watch, wanted, order, args.rate)


def _live(watch: _StateWatch, wanted: Sequence[str], order: Sequence[str], rate: float) -> int:
    from rich import box
    from rich.console import Console
    from rich.live import Live
    from rich.table import Table

    def table() -> Table:
        t = Table(
            title="MRR module states (Ctrl-C to stop)", title_justify="left",
            box=box.SIMPLE_HEAD, pad_edge=False,
        )  # fmt: skip
        for name in HEADER:
            numeric = name.endswith(("rad", "rad/s", "N·m"))
            t.add_column(name, justify="right" if numeric else "left", no_wrap=name != "fault")
        for row in watch.table_cells(wanted, order):
            style = "red" if row[-2] != "-" else ("yellow" if row[-1] == "stale" else None)
            t.add_row(*row, style=style)
        return t

    period = 1.0 / max(0.5, min(rate, 30.0))
    console = Console()
    try:
        with Live(
            table(), console=console, refresh_per_second=max(1.0, rate), transient=False
        ) as live:
            next_discovery = time.monotonic() + 2.0
            while True:
                time.sleep(period)
                if time.monotonic() > next_discovery:
                    watch.discover()
                    next_discovery = time.monotonic() + 2.0
                live.update(table())
    except KeyboardInterrupt:
        return 0
