"""``./mrr experiment faults``: inject each fault in turn during the door pull, against the truth.

One *case* is one run of the demo's graph (:func:`mrr_bringup.demo.run_case`) on the
default door with the ``force`` strategy, with one fault injected once the door has been pulled
past ``after_deg``. The faults (:func:`campaign_faults`):

- a kill -9, a 300 ms hang and a 3 s hang (SIGSTOP, then SIGCONT) of every process of the graph
  that commands modules (in the default graph, the arm controller alone);
- a module lost mid-pull: the sim cuts its CAN cable (its ``disconnected_modules`` parameter);
  the module's frames are lost both ways and its own watchdog holds it;
- 1 kHz garbage on the bus for 2 s, seeded: half on the modules' own DBC ids, the host's
  COMMAND ids included, half on any id.

The sim is the hardware: it runs on through every fault, so what it publishes (``/sim/door``,
``/sim/joint_states``) is the truth after the fault. A bus spy of this process (:class:`BusSpy`)
reads the modules' own STATUS and EMCY frames off the bus, so when each module stopped being
driven is measured at the module, whatever became of the host.

Each case gives a row (:func:`case_row`): the door's and each joint's motion after the fault,
the peak knob force after it against the pull just before it, the time until every module was
held, the final modes, and the task's result. :func:`write_tables` writes them as JSON and
Markdown. The figures are computed here from the records; nothing is taken from the stack's own
account of itself but the task's result message.
"""

from __future__ import annotations

import json
import math
import os
import random
import signal
import threading
import time
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mrr_bringup.bringup import Graph, ProcessSpec
    from mrr_bringup.evaluation import RunRecord
    from mrr_bringup.evaluator_node import RunEvaluator

#: Limits a row is judged by (issue 22): door motion after the fault, deg.
DOOR_LIMIT_DEG = 1.0
#: Largest motion of any joint after the fault, rad.
JOINT_LIMIT_RAD = 0.03
#: Largest knob force after the fault, times the pull just before it.
FORCE_LIMIT_RATIO = 1.5
#: Every module held within this long of a kill, of a hang's start or of the fault's onset, s.
HELD_LIMIT_S = 0.1
#: The pull before the fault: the mean knob force over this window before it, s.
PULL_WINDOW_S = 0.5
#: After a kill (no result can come), the truth is followed this long, s.
OBSERVE_AFTER_KILL_S = 4.0
#: The host's CPU steal is reported over this long after the fault, s.
STEAL_WINDOW_S = 0.5
#: Garbage rate on the bus, frames/s.
GARBAGE_RATE_HZ = 1000.0

#: Module modes as the firmware reports them (mrr_module.dbc, STATUS.mode).
MODE_NAMES = {0: "OFF", 1: "POSITION", 2: "TORQUE", 4: "HOMING", 5: "FAULT"}
#: A module in one of these modes is driven (by a host's setpoint); any other is held or braked.
DRIVEN_MODES = frozenset({2, 4})


class CampaignError(Exception):
    """A case could not be set up (no such process or module in the graph, a bad option)."""


@dataclass(frozen=True)
class Fault:
    """One fault to inject.

    Attributes:
        name: the case name (bag directory, row key), e.g. ``kill_arm_controller``.
        kind: ``kill``, ``hang``, ``module_lost`` or ``garbage``.
        target: the graph process (kill, hang) or the module (module_lost) it hits.
        duration: how long a hang or the garbage lasts, s.
    """

    name: str
    kind: str
    target: str = ""
    duration: float = 0.0

    def describe(self) -> str:
        """The fault in words, for the table."""
        if self.kind == "kill":
            return f"kill -9 of {self.target}"
        if self.kind == "hang":
            return f"{self.target} hung {self.duration * 1000:.0f} ms"
        if self.kind == "module_lost":
            return f"{self.target} lost (CAN cable cut)"
        return f"{GARBAGE_RATE_HZ:.0f} Hz garbage on the bus for {self.duration:g} s"


def commanding_processes(specs: Sequence[ProcessSpec]) -> list[str]:
    """The graph's processes that command modules, in start order."""
    from mrr_bringup.demo import COMMANDING_EXECUTABLES

    return [s.name for s in specs if s.executable in COMMANDING_EXECUTABLES]


def campaign_faults(specs: Sequence[ProcessSpec], module: str = "shoulder") -> list[Fault]:
    """Every fault of the campaign for a graph.

    Per process that commands modules a kill and two hangs, then ``module`` lost and the bus
    garbage.
    """
    faults: list[Fault] = []
    for process in commanding_processes(specs):
        faults += [
            Fault(f"kill_{process}", "kill", process),
            Fault(f"hang_300ms_{process}", "hang", process, 0.3),
            Fault(f"hang_3s_{process}", "hang", process, 3.0),
        ]
    faults.append(Fault(f"lost_{module}", "module_lost", module))
    faults.append(Fault("bus_garbage", "garbage", duration=2.0))
    return faults


def select_faults(faults: Sequence[Fault], names: Iterable[str]) -> list[Fault]:
    """The faults named, in the campaign's order.

    Raises:
        CampaignError: a name that is not one of ``faults``.
    """
    wanted = [n for n in names if n]
    known = {f.name for f in faults}
    unknown = [n for n in wanted if n not in known]
    if unknown:
        raise CampaignError(
            f"no fault {', '.join(unknown)} in this graph (faults: {', '.join(sorted(known))})"
        )
    return [f for f in faults if f.name in wanted]


# ------------------------------------------------------------------------------ the bus
def garbage_frame(rng: random.Random, node_ids: Sequence[int]) -> tuple[int, bytes]:
    """One garbage frame: half on a module's DBC ids (host-to-module included), half anywhere.

    Returns:
        (11-bit arbitration id, data of 0-8 bytes).
    """
    from mrr_protocol import codec

    if rng.random() < 0.5:
        frame = rng.choice(list(codec.Frame))
        arbitration_id = codec.arbitration_id(frame, rng.choice(list(node_ids)))
        length = codec.frame_length(frame) if rng.random() < 0.8 else rng.randrange(9)
    else:
        arbitration_id = rng.randrange(0x800)
        length = rng.randrange(9)
    return arbitration_id, bytes(rng.randrange(256) for _ in range(length))


@dataclass
class ModuleReport:
    """What one module said of itself on the bus: (monotonic s, mode, fault code) changes."""

    changes: list[tuple[float, int, int]] = field(default_factory=list)

    def add(self, stamp: float, mode: int, fault_code: int) -> None:
        """One report; kept only when the mode or the fault code changed."""
        if not self.changes or self.changes[-1][1:] != (mode, fault_code):
            self.changes.append((stamp, mode, fault_code))

    def mode_at(self, stamp: float) -> int | None:
        """The mode last reported at or before ``stamp`` (None: nothing yet)."""
        mode = None
        for t, m, _ in self.changes:
            if t > stamp:
                break
            mode = m
        return mode


def cut_time(last_state: float | None, requested_at: float) -> float:
    """When a module's cable was really cut, monotonic s.

    The sim cuts it once its parameter callback has run and its physics takes the next step,
    which can be well after the request (in one campaign run its answer came 110 ms late, and a
    fault timed from the request counted that time of pulling as the fault's). Read after the
    answer, the module's last STATE on the bus (``last_state``, the bus spy's kernel stamp)
    places the cut within one period. Without a STATE since the request, the request.
    """
    if last_state is None or last_state < requested_at:
        return requested_at
    return last_state


class BusSpy:
    """Reads the modules' own STATUS and EMCY frames off the bus, in a thread of its own.

    Stamps are the kernel's receive times on the monotonic clock, so a late read of this
    thread does not move them. The garbage it sends itself (:meth:`send_garbage`) is left out:
    a forged STATUS on a module's id says nothing of the module. It also keeps when each
    module's newest STATE came (:attr:`last_state`), which dates a cut cable.
    """

    def __init__(self, channel: str, port: int, node_ids: Collection[int]) -> None:
        import can
        from mrr_protocol.can_io import FrameReader

        self.node_ids = frozenset(node_ids)
        self.reports = {n: ModuleReport() for n in self.node_ids}
        #: node id -> kernel stamp (monotonic s) of its newest STATE
        self.last_state: dict[int, float] = {}
        #: the garbage this spy sent (:meth:`send_garbage`): not what a module said
        self._sent: set[tuple[int, bytes]] = set()
        self._lock = threading.Lock()
        self._bus = can.Bus(interface="udp_multicast", channel=channel, port=port, hop_limit=0)
        self._reader = FrameReader(self._bus)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._listen, name="bus-spy", daemon=True)
        self._thread.start()

    def _listen(self) -> None:
        from mrr_protocol.exceptions import ProtocolError

        from mrr_protocol import codec

        wanted = {codec.function_code(codec.Frame.STATUS), codec.function_code(codec.Frame.EMCY)}
        state = codec.function_code(codec.Frame.STATE)
        offset = time.time() - time.monotonic()
        while not self._stop.is_set():
            for frame in self._reader.read(time_offset=offset, timeout=0.02):
                arbitration = frame.arbitration_id
                if frame.is_error_frame or frame.is_extended_id:
                    continue
                if arbitration >> codec.NODE_ID_BITS == state:
                    node = arbitration & codec.NODE_ID_MASK
                    if node in self.node_ids and (arbitration, frame.data) not in self._sent:
                        with self._lock:
                            self.last_state[node] = frame.timestamp
                    continue
                if arbitration >> codec.NODE_ID_BITS not in wanted:
                    continue
                node = arbitration & codec.NODE_ID_MASK
                if node not in self.node_ids or (arbitration, frame.data) in self._sent:
                    continue
                try:
                    signals = codec.decode(arbitration, frame.data).signals
                except ProtocolError:
                    continue  # garbage on the module's ids: not what the module said
                with self._lock:
                    self.reports[node].add(
                        frame.timestamp, int(signals["mode"]), int(signals["fault_code"])
                    )

    def last_state_of(self, node_id: int) -> float | None:
        """Kernel stamp (monotonic s) of the newest STATE of ``node_id`` (None: none yet)."""
        with self._lock:
            return self.last_state.get(node_id)

    def send_garbage(self, seconds: float, seed: int, node_ids: Sequence[int]) -> int:
        """Send :func:`garbage_frame` s at :data:`GARBAGE_RATE_HZ` for ``seconds``.

        Returns:
            The number of frames sent.
        """
        import can

        rng = random.Random(seed)
        sent = 0
        next_time = time.monotonic()
        end = next_time + seconds
        while next_time < end:
            arbitration_id, data = garbage_frame(rng, node_ids)
            self._sent.add((arbitration_id, data))  # before it is sent: the spy reads it back
            message = can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
            try:
                self._bus.send(message)
                sent += 1
            except can.CanError:
                pass
            next_time += 1.0 / GARBAGE_RATE_HZ
            delay = next_time - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        return sent

    def snapshot(self) -> dict[int, ModuleReport]:
        """A copy of every module's reported changes."""
        with self._lock:
            return {n: ModuleReport(list(r.changes)) for n, r in self.reports.items()}

    def close(self) -> None:
        """Stop the thread and release the bus."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._reader.close()
        self._bus.shutdown()


# ------------------------------------------------------------------------------ injection
class FaultInjector:
    """A :class:`mrr_bringup.demo.FaultHook`: injects one fault once the pull is past a point.

    Args:
        fault: what to inject.
        can_channel, can_port: the graph's bus (the spy's and the garbage's).
        modules: the arm's CAN modules, name to node id.
        after_deg: inject once the door is past this angle, in the ``pull`` stage, deg.
        seed: the garbage's seed.
    """

    def __init__(  # noqa: PLR0917 - the fault, its bus and its trigger
        self,
        fault: Fault,
        can_channel: str,
        can_port: int,
        modules: dict[str, int],
        after_deg: float = 5.0,
        seed: int = 22,
    ) -> None:
        if fault.kind == "module_lost" and fault.target not in modules:
            raise CampaignError(f"no module {fault.target} to lose (modules: {', '.join(modules)})")
        self.fault = fault
        self.channel = can_channel
        self.port = can_port
        self.modules = dict(modules)
        self.after_deg = after_deg
        self.seed = seed
        self.graph: Graph | None = None
        self.evaluator: RunEvaluator | None = None
        self.spy: BusSpy | None = None
        #: monotonic s when the fault began
        self.injected_at: float | None = None
        #: sim time of the last /sim/door sample before the fault (at most 50 ms before it)
        self.fault_sim_time: float | None = None
        self.injected_at_deg: float | None = None
        self.garbage_sent = 0
        #: the host's CPU steal (host_steal) at the fault and STEAL_WINDOW_S after it, s
        self.steal_at_fault: tuple[float | None, float | None] = (None, None)
        self.stages: list[str] = []
        self.reports: dict[int, ModuleReport] = {}

    # -- FaultHook
    def start(self, graph: Graph, evaluator: RunEvaluator) -> None:
        """Check the target is there and start the bus spy, before the goal."""
        self.graph = graph
        self.evaluator = evaluator
        if self.fault.kind in ("kill", "hang") and graph.pid(self.fault.target) is None:
            raise CampaignError(f"no running process {self.fault.target} in the graph")
        if self.fault.kind == "module_lost":
            self._disconnect([""])  # finds the sim's parameter service before the goal
        self.spy = BusSpy(self.channel, self.port, self.modules.values())

    def update(self, stage: str, angle_deg: float) -> None:
        """Inject the fault once the pull passes ``after_deg`` (a hang returns after it)."""
        if not self.stages or self.stages[-1] != stage:
            self.stages.append(stage)
        if self.injected_at is None and stage == "pull" and angle_deg > self.after_deg:
            self._inject(angle_deg)

    def may_exit(self) -> Collection[str]:
        """The killed process, once it is killed."""
        return {self.fault.target} if self.fault.kind == "kill" and self.injected_at else ()

    def finished(self) -> bool:
        """After a kill: the truth has been followed for :data:`OBSERVE_AFTER_KILL_S`."""
        if self.fault.kind != "kill" or self.injected_at is None:
            return False
        return time.monotonic() - self.injected_at >= OBSERVE_AFTER_KILL_S

    def ended(self) -> None:
        """Keep what the spy saw and stop it (before the graph's shutdown hold)."""
        if self.spy is not None:
            self.reports = self.spy.snapshot()
            self.spy.close()
            self.spy = None

    # -- the faults
    def _inject(self, angle_deg: float) -> None:
        assert self.graph is not None and self.evaluator is not None and self.spy is not None
        self.injected_at_deg = angle_deg
        self.fault_sim_time = self.evaluator.door_stamp()
        self._watch_steal()
        fault = self.fault
        if fault.kind in ("kill", "hang"):
            pid = self.graph.pid(fault.target)
            if pid is None:
                raise CampaignError(f"{fault.target} is not running at the fault")
            self.injected_at = time.monotonic()
            if fault.kind == "kill":
                os.killpg(pid, signal.SIGKILL)
            else:
                os.killpg(pid, signal.SIGSTOP)
                try:
                    time.sleep(fault.duration)
                finally:
                    os.killpg(pid, signal.SIGCONT)
        elif fault.kind == "module_lost":
            requested = time.monotonic()
            self._disconnect([fault.target])  # answered: the cut is in force
            time.sleep(0.05)  # the spy reads the last STATE that got through
            last = self.spy.last_state_of(self.modules[fault.target])
            self.injected_at = cut_time(last, requested)
            # the sim time of the cut: the newest door sample's, less the wall time since (the
            # sim runs at real time in the campaign's graph; the sample's own delay makes this
            # a little early, so the motion after the fault is counted from a little before)
            stamp = self.evaluator.door_stamp()
            if stamp is not None:
                self.fault_sim_time = stamp - (time.monotonic() - self.injected_at)
        else:
            self.injected_at = time.monotonic()
            self.garbage_sent = self.spy.send_garbage(
                fault.duration, self.seed, sorted(self.modules.values())
            )

    def _watch_steal(self) -> None:
        """Read the host's CPU steal now and :data:`STEAL_WINDOW_S` later (a timer thread)."""
        first = host_steal()

        def later() -> None:
            self.steal_at_fault = (first, host_steal())

        timer = threading.Timer(STEAL_WINDOW_S, later)
        timer.daemon = True
        timer.start()

    def _disconnect(self, names: list[str]) -> None:
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        assert self.evaluator is not None
        value = ParameterValue(type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=names)
        request = SetParameters.Request(
            parameters=[Parameter(name="disconnected_modules", value=value)]
        )
        response = self.evaluator.call(SetParameters, "/sim/set_parameters", request, 10.0)
        if not response.results or not response.results[0].successful:
            reason = response.results[0].reason if response.results else "no answer"
            raise CampaignError(f"the sim refused to disconnect {names}: {reason}")


# ------------------------------------------------------------------------------ figures
def motion_after(samples: Sequence[tuple[float, float]], t_fault: float) -> float | None:
    """Largest |value - value at the fault| over the samples from the fault on.

    The value at the fault is the last sample at or before ``t_fault`` (the first after it when
    there is none). None when no sample comes at or after the fault.
    """
    before = [v for t, v in samples if t <= t_fault]
    after = [v for t, v in samples if t >= t_fault]
    if not after:
        return None
    start = before[-1] if before else after[0]
    return max(abs(v - start) for v in after)


def pull_before(door: Sequence[tuple[float, ...]], t_fault: float) -> float | None:
    """Mean |knob force| over :data:`PULL_WINDOW_S` before the fault, N (``/sim/door`` rows)."""
    window = [
        math.sqrt(fx * fx + fy * fy + fz * fz)
        for t, _angle, fx, fy, fz, *_ in door
        if t_fault - PULL_WINDOW_S <= t <= t_fault
    ]
    return sum(window) / len(window) if window else None


def held_after(
    reports: dict[int, ModuleReport], injected_at: float, watched: Collection[int]
) -> float | None:
    """Time from the fault until none of the ``watched`` modules was driven any more, s.

    A module counts as held once its own report says a mode outside :data:`DRIVEN_MODES`
    (POSITION hold, FAULT holding, or OFF with the brake on) and stays so. None when one of them
    was driven still at the end of the record.
    """
    latest = injected_at
    for node in watched:
        changes = reports[node].changes
        if not changes or changes[-1][1] in DRIVEN_MODES:
            return None
        # the start of the last run of non-driven reports
        since = changes[-1][0]
        for t, mode, _ in reversed(changes):
            if mode in DRIVEN_MODES:
                break
            since = t
        latest = max(latest, since)
    return latest - injected_at


def case_row(fault: Fault, injector: FaultInjector, entry: dict[str, Any], record: RunRecord):
    """One row of the campaign's table (see the module docstring), with its verdicts."""
    t_fault = injector.fault_sim_time
    row: dict[str, Any] = {
        "fault": fault.name,
        "description": fault.describe(),
        "kind": fault.kind,
        "target": fault.target,
        "injected": injector.injected_at is not None,
        "injected_at_deg": _round(injector.injected_at_deg, 2),
        "task_success": bool(entry.get("success")),
        "task_message": entry.get("message", ""),
        "failed_module": entry.get("failed_module", ""),
        "door_angle_deg": entry.get("door_angle_deg"),
        "bag": entry.get("bag"),
        "stages": injector.stages,
        "exit_codes": entry.get("exit_codes"),
    }
    if t_fault is None or injector.injected_at is None:
        row["verdict"] = "not injected (the pull never passed the injection angle)"
        row["pass"] = False
        return row
    door = [(t, math.degrees(a)) for t, a, *_ in record.door]
    row["door_after_fault_deg"] = _round(motion_after(door, t_fault), 2)
    joints: dict[str, float | None] = {}
    for i, name in enumerate(record.joint_truth_names):
        series = [(t, q[i]) for t, q in record.joint_truth]
        joints[name] = _round(motion_after(series, t_fault), 4)
    row["joint_motion_rad"] = joints
    known = [v for v in joints.values() if v is not None]
    row["largest_joint_motion_rad"] = max(known) if known else None
    after = [peak for t, peak in record.knob_force_peaks if t >= t_fault]
    row["peak_knob_force_n"] = _round(max(after, default=None), 1)
    row["pull_before_fault_n"] = _round(pull_before(record.door, t_fault), 1)
    lost = {injector.modules[fault.target]} if fault.kind == "module_lost" else set()
    watched = [n for n in injector.modules.values() if n not in lost]
    reports = injector.reports
    row["held_after_s"] = _round(held_after(reports, injector.injected_at, watched), 3)
    names = {n: m for m, n in injector.modules.items()}
    final: dict[str, str] = {}
    for node in sorted(injector.modules.values()):
        if node in lost:
            final[names[node]] = "cut off (its own watchdog)"
            continue
        changes = reports.get(node, ModuleReport()).changes
        final[names[node]] = MODE_NAMES.get(changes[-1][1], str(changes[-1][1])) if changes else "?"
    row["final_modes"] = final
    # what each module said of itself from just before the fault: [s after it, mode, fault code]
    row["module_reports"] = {
        names[node]: [
            [round(t - injector.injected_at, 4), MODE_NAMES.get(mode, str(mode)), code]
            for t, mode, code in reports.get(node, ModuleReport()).changes
            if t >= injector.injected_at - 0.5
        ]
        for node in sorted(injector.modules.values())
        if node not in lost
    }
    if fault.kind == "garbage":
        row["garbage_frames"] = injector.garbage_sent
    first, later = injector.steal_at_fault
    if first is not None and later is not None:
        # a vCPU the hypervisor took for 100 ms in this window delays everything on it
        row["host_steal_after_fault_s"] = round(later - first, 2)
    row.update(judge(row))
    return row


def judge(row: dict[str, Any]) -> dict[str, Any]:
    """The row's verdicts against the issue's limits; ``pass`` when every one holds."""
    checks: dict[str, bool] = {}
    door = row.get("door_after_fault_deg")
    checks["door"] = door is not None and door <= DOOR_LIMIT_DEG
    joint = row.get("largest_joint_motion_rad")
    checks["joints"] = joint is not None and joint <= JOINT_LIMIT_RAD
    peak, pull = row.get("peak_knob_force_n"), row.get("pull_before_fault_n")
    checks["knob_force"] = peak is not None and bool(pull) and peak <= FORCE_LIMIT_RATIO * pull
    held = row.get("held_after_s")
    checks["held"] = held is not None and held <= HELD_LIMIT_S
    message = str(row.get("task_message", ""))
    checks["task_stopped_with_cause"] = not row.get("task_success") and bool(message)
    failed = [k for k, ok in checks.items() if not ok]
    return {
        "checks": checks,
        "pass": not failed,
        "verdict": "ok" if not failed else "; ".join(failed),
    }


def _round(value: float | None, digits: int) -> float | None:
    return None if value is None or not math.isfinite(value) else round(float(value), digits)


# ------------------------------------------------------------------------------ tables
def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """The campaign's table in Markdown, one line per fault."""

    def fmt(value: Any, unit: str = "") -> str:
        return "—" if value is None else f"{value}{unit}"

    lines = [
        "| fault | door after | largest joint | peak knob force (pull before) | every module "
        "held after | final modes | task result | ok | runs |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        modes = row.get("final_modes") or {}
        counted: dict[str, int] = {}
        for mode in modes.values():
            counted[mode] = counted.get(mode, 0) + 1
        mode_text = ", ".join(f"{n} {m}" for m, n in counted.items()) or "—"
        held = row.get("held_after_s")
        force = f"{fmt(row.get('peak_knob_force_n'), ' N')} "
        force += f"({fmt(row.get('pull_before_fault_n'), ' N')})"
        verdict = "yes" if row.get("pass") else f"no: {row.get('verdict', '')}"
        lines.append(
            f"| {row['description']} | {fmt(row.get('door_after_fault_deg'), ' deg')} "
            f"| {fmt(row.get('largest_joint_motion_rad'), ' rad')} | {force} "
            f"| {_held_text(held, row.get('host_steal_after_fault_s'))} | {mode_text} "
            f"| {_cell(row.get('task_message', ''))} | {verdict} "
            f"| {1 + len(row.get('earlier_attempts') or [])} |"
        )
    lost = [(row["description"], a) for row in rows for a in row.get("earlier_attempts") or []]
    if lost:
        lines.append("")
        lines.append(
            "Runs that ended before their fault was injected, and were run again (the host's "
            "CPU steal during the run, from /proc/stat):"
        )
        lines += [
            f"- {description}: {_cell(a.get('task_message') or '')} "
            f"(host steal {a.get('host_steal_s')} s)"
            for description, a in lost
        ]
    return "\n".join(lines) + "\n"


def _held_text(held: float | None, steal: float | None) -> str:
    """``51 ms``, with the host's CPU steal in the half second after the fault when there was."""
    text = "—" if held is None else f"{held * 1000:.0f} ms"
    return text + (f" (host stole {steal * 1000:.0f} ms)" if steal else "")


def _cell(text: str, limit: int = 140) -> str:
    text = " ".join(str(text).split()).replace("|", "/")
    return text if len(text) <= limit else text[: limit - 1] + "…"


def write_tables(rows: Sequence[dict[str, Any]], out_dir: Path, json_file: Path | None) -> Path:
    """``faults.json`` and ``faults.md`` in ``out_dir`` (and ``json_file`` when given)."""
    document = {
        "limits": {
            "door_deg": DOOR_LIMIT_DEG,
            "joint_rad": JOINT_LIMIT_RAD,
            "knob_force_ratio": FORCE_LIMIT_RATIO,
            "held_s": HELD_LIMIT_S,
        },
        "faults": list(rows),
    }
    text = json.dumps(document, indent=2)
    (out_dir / "faults.json").write_text(text + "\n")
    if json_file is not None:
        json_file.write_text(text + "\n")
    table = out_dir / "faults.md"
    table.write_text(markdown_table(rows))
    return table


# ------------------------------------------------------------------------------ the campaign
def host_steal() -> float | None:
    """CPU time the hypervisor took from this machine's CPUs since boot, s (None: unknown).

    The ``steal`` column of ``/proc/stat``. On the 2-core virtual machine this project is
    measured on, the host takes a CPU for 100 ms at a time (10 ticks) under load; a control
    loop on that CPU then misses its cycles and the modules' 50 ms watchdogs rightly trip.
    """
    try:
        with open("/proc/stat") as stat:
            fields = stat.readline().split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


@dataclass
class CaseSetup:
    """What every case of a campaign shares: the graph, the arm's modules, the trigger."""

    graph_file: Path
    modules: dict[str, int]
    channel: str = "239.74.163.2"
    after_deg: float = 5.0
    seed: int = 22


def case_setup(graph_file: Path | None = None, **options: Any) -> CaseSetup:
    """The :class:`CaseSetup` of a graph file (default: the installed demo graph)."""
    import mrr_description

    from mrr_bringup.demo import _sim_param, default_graph, graph_assembly

    graph_file = graph_file or default_graph()
    arm = mrr_description.get_assembly(graph_assembly(graph_file))
    channel = str(_sim_param(graph_file, "can.channel", "239.74.163.2"))
    modules = {m.name: m.node_id for m in arm.can_modules}
    return CaseSetup(graph_file, modules, channel, **options)


def run_fault_case(
    fault: Fault,
    setup: CaseSetup,
    out_dir: Path,
    *,
    index: int = 0,
    attempts: int = 3,
    stream: Any = None,
    echo: Any = print,
) -> dict[str, Any]:
    """One case: the force goal with ``fault`` injected mid-pull; its row (:func:`case_row`).

    A run whose task ended before the fault could be injected (a stall of the host, seen as
    ``host_steal_s``, aborted it first) says nothing about the fault: it is run again, up to
    ``attempts`` runs in all, and the row lists the runs lost that way (``earlier_attempts``).
    """
    from mrr_bringup.demo import DemoError, RunSpec, _can_port, run_case
    from mrr_bringup.progress import DoorProgress

    lost: list[dict[str, Any]] = []
    row: dict[str, Any] = {}
    for attempt in range(attempts):
        stale = out_dir / fault.name
        if stale.exists():
            import shutil

            shutil.rmtree(stale)
        run = RunSpec(fault.name, "force")
        port = _can_port(index * attempts + attempt)
        injector = FaultInjector(
            fault, setup.channel, port, setup.modules, setup.after_deg, setup.seed
        )
        progress = DoorProgress(run.target_deg, label=f"[faults] {fault.name} ", stream=stream)
        steal_before = host_steal()
        try:
            entry, record = run_case(
                run, out_dir, setup.graph_file, index=index * attempts + attempt,
                progress=progress, fault=injector, follow_joint_truth=True, result_timeout=120.0,
            )  # fmt: skip
            row = case_row(fault, injector, entry, record)
        except DemoError as exc:
            row = {"fault": fault.name, "description": fault.describe(), "injected": False,
                   "pass": False, "verdict": f"the run failed: {exc}",
                   "task_message": str(exc)}  # fmt: skip
        finally:
            progress.close()
        steal_after = host_steal()
        if steal_before is not None and steal_after is not None:
            row["host_steal_s"] = round(steal_after - steal_before, 2)
        if row.get("injected"):
            break
        lost.append({k: row.get(k) for k in ("task_message", "verdict", "host_steal_s")})
        if attempt + 1 < attempts:
            echo(
                f"[faults] {fault.name}: ended before the fault ({row.get('task_message')}); again"
            )
    row["earlier_attempts"] = lost[:-1] if not row.get("injected") else lost
    return row


def run_campaign(
    out_dir: Path,
    graph_file: Path | None = None,
    only: Sequence[str] = (),
    *,
    after_deg: float = 5.0,
    module: str = "shoulder",
    seed: int = 22,
    attempts: int = 3,
    json_file: Path | None = None,
    echo: Any = print,
    stream: Any = None,
) -> int:
    """Run every fault of the campaign (or those in ``only``) and write the tables.

    Returns:
        0 when every row passed, 1 otherwise.

    Raises:
        CampaignError: an unknown fault or module name.
    """
    from mrr_bringup.bringup import load_graph

    setup = case_setup(graph_file, after_deg=after_deg, seed=seed)
    if module not in setup.modules:
        raise CampaignError(f"no module {module} in the arm (modules: {', '.join(setup.modules)})")
    faults = campaign_faults(load_graph(setup.graph_file), module)
    if only:
        faults = select_faults(faults, only)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for index, fault in enumerate(faults):
        echo(f"[faults] {index + 1}/{len(faults)}: {fault.describe()}, past {after_deg:g} deg")
        row = run_fault_case(
            fault, setup, out_dir, index=index, attempts=attempts, stream=stream, echo=echo
        )
        rows.append(row)
        echo(f"[faults] {fault.name}: {'ok' if row.get('pass') else row.get('verdict')}")
    table = write_tables(rows, out_dir, json_file)
    echo(table.read_text())
    echo(f"[faults] wrote {out_dir / 'faults.json'} and {table}")
    return 0 if all(r.get("pass") for r in rows) else 1
