"""The main job: bring the whole graph up headless, open the door, record, and report.

One *run* is one graph bring-up (sim, six joint drivers, wrist, supervisor, recorder, as in
``config/graph.yaml``) on one door, one ``/mrr/open_door`` goal, one bag. Runs are independent:
each starts from the sim's initial state and has its own CAN port (UDP multicast, TTL 0), so
nothing of one run leaks into the next, nor into anyone else's graph on the same host.

This process plays two roles the supervisor must not: *perception* (the knob pose handed to the
goal is computed from the sim's own door parameters and cart placement) and *evaluation* (it
subscribes to ``/sim/door`` for the true door angle and the knob wrench from the grasp
constraint). The supervisor itself never sees either. The rest of what a run is judged on (the
commanded pull, the joint torques) is read from the run's bag once it is closed: live, those
250 Hz topics took CPU from the graph under test.

The scene (door cases, cart placement, knob pose) is :mod:`mrr_sim.scenario`; how a run is
judged (steady pulling, the knob-force figures, the summary entry) is
:mod:`mrr_bringup.evaluation`; the live evaluator node is :mod:`mrr_bringup.evaluator_node`.
This module only orchestrates: the graph of a run, the run itself, the demo's runs.

:func:`run_demo` is ``./mrr demo`` (``make demo``); :func:`run_case` is the unit the sweep uses.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Collection, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import IO, Any, Protocol

from mrr_sim.scenario import DoorCase, cart_placement, knob_pose_in_base
from mrr_sim.sim_errors import SimConfigError

from mrr_bringup.bringup import (
    COMMANDING_EXECUTABLES,
    Graph,
    ProcessSpec,
    load_graph,
    with_can_port,
)
from mrr_bringup.evaluation import (
    SUMMARY_FIELDS,
    RunRecord,
    one_line,
    read_bag_series,
    release_angle,
    run_entry,
)
from mrr_bringup.evaluator_node import RunEvaluator
from mrr_bringup.exceptions import MrrError
from mrr_bringup.progress import DoorProgress

#: Time allowed for the graph to come up (executables, discovery, first module states), s.
STARTUP_TIMEOUT = 60.0


class DemoError(MrrError):
    """A run could not be carried out (graph did not come up, a process died, a timeout)."""


@dataclass(frozen=True)
class RunSpec:
    """One door-opening run.

    Attributes:
        name: run name (bag directory name and log prefix).
        strategy: ``force``, ``multimode``, ``adaptive`` or ``position``.
        door: the world.
        pull_force: commanded pull, N.
        target_deg: target door angle, deg.
        radius_estimate: position baseline only: the radius it assumes, m.
        active_joint: multimode only: "" for the thesis default.
    """

    name: str
    strategy: str
    door: DoorCase = field(default_factory=DoorCase)
    pull_force: float = 30.0
    target_deg: float = 30.0
    radius_estimate: float = 0.0
    active_joint: str = ""


# ------------------------------------------------------------------------------ graph
def graph_for_run(
    graph_file: Path,
    run: RunSpec,
    bag_dir: Path,
    can_port: int,
    cart: tuple[float, float, float],
    *,
    work_dir: Path | None = None,
) -> list[ProcessSpec]:
    """The graph of ``graph_file`` with this run's door, cart, CAN port and bag directory.

    Args:
        graph_file: the graph (``config/graph.yaml``).
        run: the run.
        bag_dir: its bag directory.
        can_port: its CAN bus (udp_multicast) port.
        cart: the cart's start pose (x m, y m, yaw rad).
        work_dir: where a run's own params file goes (the mirrored door's, below).

    Raises:
        DemoError: a run that needs its own params file and has no ``work_dir``.
    """
    out: list[ProcessSpec] = []
    for loaded in load_graph(graph_file):
        spec = loaded
        extra: list[tuple[str, Any]] = []
        if spec.package == "mrr_sim" and spec.executable == "sim":
            extra += [
                *run.door.sim_parameters().items(),
                # the knob sits 0.1 m in from the free edge at least (the sim's 0.9 m door
                # holds knobs up to 0.8 m; the sweep's 1.0 m door is 1.1 m wide)
                ("door.width", max(0.9, float(run.door.knob_radius) + 0.1)),
                ("cart.x", float(cart[0])),
                ("cart.y", float(cart[1])),
                ("cart.yaw", float(cart[2])),
                ("arm.waist_start", run.door.waist_start),
            ]
        elif spec.package == "mrr_arm_controller" and run.door.hinge_side != "left":
            # The position baseline is told the hinge's side, as it is told the radius (+1: on
            # the tool's +x side at the grasp, which the mirrored door's is). Not as a `-p`: a
            # `-p` rule joins the `/**` section of the first params file that has one (the
            # drivers'), and the supervisor's own `/mrr/supervisor` section, read later, wins
            # over it. A params file of its own, after the others, wins.
            if work_dir is None:
                raise DemoError(f"run '{run.name}': the mirrored door needs a work directory")
            work_dir.mkdir(parents=True, exist_ok=True)
            path = work_dir / "supervisor_run.yaml"
            path.write_text(
                "/mrr/supervisor:\n  ros__parameters:\n"
                f"    task:\n      hinge_side: {-run.door.side}\n"
            )
            spec = replace(spec, params_files=(*spec.params_files, path))
        elif spec.package == "mrr_bringup" and spec.executable == "recorder":
            extra += [("output", str(bag_dir)), ("recording", True)]
        out.append(replace(spec, parameters=(*spec.parameters, *extra)))
    return with_can_port(out, can_port)  # the bus as `./mrr bringup` sets it


def _sim_param(graph_file: Path, name: str, default: Any) -> Any:
    """A parameter of the sim in the graph (e.g. ``door.knob_height``), as the sim gets it.

    The graph entry's own ``parameters`` win over its params files, and a later params file
    over an earlier one, as on the command line the graph builds.
    """
    import yaml

    value = default
    for spec in load_graph(graph_file):
        if spec.package != "mrr_sim":
            continue
        for path in spec.params_files:
            data = yaml.safe_load(path.read_text()) or {}
            for section in data.values():
                params = (section or {}).get("ros__parameters", {})
                if name in params:
                    value = params[name]
        value = dict(spec.parameters).get(name, value)
    return value


def _wait(condition: Callable[[], object], timeout: float, what: str, alive: Callable[[], None]):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        alive()
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    raise DemoError(f"timed out after {timeout:.0f} s waiting for {what}")


class FaultHook(Protocol):
    """What :func:`run_case` tells a fault injector (:mod:`mrr_bringup.fault_campaign`)."""

    def start(self, graph: Graph, evaluator: RunEvaluator) -> None:
        """The graph is up and healthy; the goal is about to be sent."""

    def update(self, stage: str, angle_deg: float) -> None:
        """The task's stage and the true door angle, every 50 ms or so while the goal runs."""

    def may_exit(self) -> Collection[str]:
        """The graph's processes whose exit does not end the run (the ones it killed)."""

    def finished(self) -> bool:
        """Stop waiting for the goal's result (none will come: its server was killed)."""

    def ended(self) -> None:
        """The run is over; the graph is about to be stopped."""


def _can_port(index: int) -> int:
    """A UDP port of this run's own for the CAN multicast group (TTL 0)."""
    return 44000 + (os.getpid() * 7 + index * 131) % 4000


def run_case(
    run: RunSpec,
    out_dir: Path,
    graph_file: Path,
    *,
    index: int = 0,
    snapshot: Path | None = None,
    log: IO[str] | None = None,
    result_timeout: float = 240.0,
    progress: DoorProgress | None = None,
    fault: FaultHook | None = None,
    follow_joint_truth: bool = False,
) -> tuple[dict[str, Any], RunRecord]:
    """Bring the graph up, run one goal, evaluate it, stop the graph (finalising the bag).

    ``progress``, when given, is told the start-up steps, each stage change and the true door
    angle while the goal runs (:mod:`mrr_bringup.progress`). ``fault``, when given, injects a
    fault during the goal (:class:`FaultHook`). ``follow_joint_truth``: the record holds
    ``/sim/joint_states`` too (the sim's truth).

    Returns:
        The run's summary entry (the keys of ``summary.json``, plus diagnostics), and what the
        evaluator followed live.

    Raises:
        DemoError: the graph did not come up, a process died, or no result came in time.
    """
    import mrr_description
    import pinocchio as pin

    out_dir.mkdir(parents=True, exist_ok=True)
    bag_dir = out_dir / run.name
    if bag_dir.exists() and any(bag_dir.iterdir()):
        raise DemoError(f"bag directory {bag_dir} exists and is not empty; remove it first")
    # A DDS domain of the run's own (101..109: between ./mrr's 1..100 and the tests' 110..229):
    # `./mrr` processes of one checkout share a domain, and a second supervisor on it would
    # answer our goal too.
    os.environ["ROS_DOMAIN_ID"] = str(101 + (os.getpid() + index) % 9)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    assembly = str(_sim_param(graph_file, "assembly", "thesis_arm"))
    try:
        cart = cart_placement(run.door, assembly)
    except SimConfigError as exc:
        raise DemoError(f"run '{run.name}': no cart placement for this door: {exc}") from None
    knob_height = (
        float(run.door.knob_height)
        if run.door.knob_height is not None
        else float(_sim_param(graph_file, "door.knob_height", 1.01))
    )
    log_dir = out_dir / "logs" / run.name
    log_dir.mkdir(parents=True, exist_ok=True)
    specs = graph_for_run(graph_file, run, bag_dir, _can_port(index), cart, work_dir=log_dir)
    sink = log or (log_dir.parent / f"{run.name}.log").open("w")
    graph = Graph(specs, log_dir=log_dir, out=sink)
    evaluator: RunEvaluator | None = None
    started = time.monotonic()
    try:
        graph.start()
        if progress is not None:
            progress.note("graph started; waiting for every module to report healthy")

        def alive() -> None:
            spared = fault.may_exit() if fault is not None else ()
            dead = next((name for name in graph.exited() if name not in spared), None)
            if dead is not None:
                raise DemoError(
                    f"process '{dead}' exited during run '{run.name}'; see {log_dir}/{dead}.log"
                )

        from mrr_supervisor.endpoints import EndpointKind, build_endpoints

        arm = mrr_description.get_assembly(assembly)
        # the nodes the supervisor talks to: a group node (the DAUJ's wrist node) if any
        endpoints = build_endpoints(arm.joint_names, {j.name: j.can_modules for j in arm.joints})
        groups = [e.node for e in endpoints if e.kind is EndpointKind.GROUP]
        evaluator = RunEvaluator(
            arm.urdf(),
            arm.can_module_names,
            groups[0] if groups else "",
            follow_joint_truth=follow_joint_truth,
        )
        ev = evaluator
        _wait(ev.action.server_is_ready, STARTUP_TIMEOUT, "the open_door server", alive)

        def healthy() -> bool:
            ev.clear_faults()
            return ev.ready(len(arm.can_module_names) + len(groups))

        try:
            _wait(
                lambda: ev.joint_states_seen > 10 and ev.door_angle() is not None and healthy(),
                STARTUP_TIMEOUT,
                "every module healthy and the sim running",
                alive,
            )
        except DemoError as exc:
            raise DemoError(f"{exc}: {ev.unhealthy() or 'no module states'}") from None
        ev.stop_startup_watch()
        if progress is not None:
            progress.note("every module healthy; sending the goal")
        if fault is not None:
            fault.start(graph, ev)
        time.sleep(1.0)  # the recorder discovers topics every 0.2 s
        goal = ev.OpenDoor.Goal()
        knob = knob_pose_in_base(cart, run.door.knob_radius, knob_height, run.door.side)
        goal.knob_pose.header.frame_id = "mrr_base"
        p, o = goal.knob_pose.pose.position, goal.knob_pose.pose.orientation
        p.x, p.y, p.z = (float(v) for v in knob[:3, 3])
        o.x, o.y, o.z, o.w = (float(v) for v in pin.Quaternion(knob[:3, :3]).coeffs())
        goal.pull_force = float(run.pull_force)
        goal.target_angle = math.radians(run.target_deg)
        goal.strategy = run.strategy
        goal.active_joint = run.active_joint
        goal.radius_estimate = float(run.radius_estimate)
        sending = ev.in_executor(lambda: ev.action.send_goal_async(goal))

        def accepted() -> Any:
            sent = sending.result() if sending.done() else None
            return sent is not None and sent.done() and sent.result()

        handle = _wait(accepted, 10.0, "goal acceptance", alive)
        if not handle.accepted:
            raise DemoError(f"the supervisor rejected the goal of run '{run.name}'")
        asking = ev.in_executor(handle.get_result_async)

        def answered() -> Any:
            if fault is not None and fault.finished():
                return _NO_RESULT
            result_future = asking.result() if asking.done() else None
            return result_future is not None and result_future.done() and result_future.result()

        def watching() -> None:
            alive()
            stage = ev.stage()
            angle = ev.door_angle()
            angle_deg = math.degrees(angle) if angle is not None else math.nan
            if progress is not None:
                progress.update(stage, angle_deg)
            if fault is not None:
                fault.update(stage, angle_deg)

        wrapped = _wait(
            answered,
            result_timeout,
            f"the result of run '{run.name}'",
            watching,
        )
        result = None if wrapped is _NO_RESULT else wrapped.result
        time.sleep(0.5)  # the last /sim/door samples
        if snapshot is not None and ev.snapshot.wait_for_service(timeout_sec=5.0):
            from mrr_msgs.srv import Snapshot

            # Rendering pauses the sim's physics, and so its modules, for about 0.25 s: the
            # processes that command them stop first (they command a hold as they go), or
            # they would rightly declare every module lost.
            graph.stop_processes(COMMANDING_EXECUTABLES)
            req = Snapshot.Request(path=str(snapshot.resolve()), width=960, height=720)
            shot = ev.snapshot.call_async(req)
            _wait(shot.done, 30.0, "the snapshot", lambda: None)
        record = ev.live_record()
        released = release_angle(record)
        angle = released if released is not None else ev.door_angle()
    finally:
        if fault is not None:
            fault.ended()
        if evaluator is not None:
            evaluator.close()
        codes = graph.stop()
        if log is None:
            sink.close()
    record.commands, record.efforts, record.joint_names = read_bag_series(bag_dir)
    entry = run_entry(
        run, record, result=result, angle=angle, bag_dir=bag_dir, started=started, codes=codes
    )
    return entry, record


#: What :func:`run_case` waits for in place of a result that cannot come.
_NO_RESULT = object()


# ------------------------------------------------------------------------------ the demo
DEMO_RUNS = (
    RunSpec("force", "force"),
    RunSpec("multimode", "multimode"),
)


def default_graph() -> Path:
    """The installed default graph file."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("mrr_bringup")) / "config" / "graph.yaml"


def graph_assembly(graph_file: Path) -> str:
    """The arm assembly a graph file runs (its sim's ``assembly`` parameter)."""
    return str(_sim_param(graph_file, "assembly", "thesis_arm"))


def default_output(root: Path, graph_file: Path | None) -> Path:
    """Where ``./mrr demo`` writes without ``-o``.

    ``results/demo`` for the default graph, ``results/demo_<assembly>`` for a graph given
    with ``--config``, so one arm's demo never overwrites another's.
    """
    if graph_file is None:
        return root / "results" / "demo"
    return root / "results" / f"demo_{graph_assembly(graph_file)}"


def run_provenance(graph_file: Path) -> dict[str, Any]:
    """What summary.json records about the run: assembly, graph file, git commit."""
    import subprocess

    root = Path(os.environ.get("MRR_ROOT", Path(__file__).resolve().parents[3]))
    try:
        git = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True, text=True, timeout=10, check=False,
        )  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=10, check=False,
        )  # fmt: skip
        commit = git.stdout.strip() if git.returncode == 0 else None
        modified = bool(dirty.stdout.strip()) if dirty.returncode == 0 else None
    except (OSError, subprocess.TimeoutExpired):
        commit, modified = None, None
    return {
        "assembly": graph_assembly(graph_file),
        "graph": str(Path(graph_file).resolve()),
        "git_commit": commit,
        "git_modified": modified,
    }


def _bag_file(bag_dir: Path) -> str:
    files = sorted(bag_dir.glob("*.mcap"))
    return str(files[0]) if files else str(bag_dir)


def run_demo(
    out_dir: Path,
    graph_file: Path | None = None,
    runs: Sequence[RunSpec] = DEMO_RUNS,
    report: bool = True,
    echo: Callable[[str], None] = print,
    *,
    stream: IO[str] | None = None,
) -> int:
    """``./mrr demo``: every run of ``runs``, then summary.json, plots, snapshot, a summary.

    Each run's progress (stage changes, door angle) goes to ``stream`` (default stdout): a
    progress bar on a terminal, plain lines otherwise.

    Returns:
        0 when every run reached its target, else 1.
    """
    graph_file = graph_file or default_graph()
    out_dir.mkdir(parents=True, exist_ok=True)
    for run in runs:
        stale = out_dir / run.name
        if stale.exists():
            import shutil

            shutil.rmtree(stale)
    entries = []
    provenance = run_provenance(graph_file)  # the code as it was when the runs began
    start = time.monotonic()
    for index, run in enumerate(runs):
        echo(
            f"[demo] run {index + 1}/{len(runs)}: {run.strategy} on r = {run.door.knob_radius} m, "
            f"M_f = {run.door.friction_moment} N·m, {run.pull_force:g} N to {run.target_deg:g} deg"
        )
        shot = out_dir / "snapshot.png" if index == 0 else None
        progress = DoorProgress(run.target_deg, label=f"[demo] {run.name} ", stream=stream)
        try:
            entry, _ = run_case(
                run, out_dir, graph_file, index=index, snapshot=shot, progress=progress
            )
        except DemoError as exc:
            progress.close()
            echo(f"[demo] run '{run.name}' failed: {exc}")
            entry = {"name": run.name, "strategy": run.strategy, "success": False,
                     "message": str(exc), "bag": str(out_dir / run.name)}  # fmt: skip
        progress.close()
        entry["bag"] = _bag_file(Path(entry["bag"]))
        _add_frames(Path(entry["bag"]), echo)
        entries.append(entry)
        echo(f"[demo]   {one_line(entry)}")
    summary = {
        **provenance,
        "runs": [{k: e.get(k) for k in SUMMARY_FIELDS} for e in entries],
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out_dir / "details.json").write_text(json.dumps({"runs": entries}, indent=2) + "\n")
    if report:
        _reports(entries, out_dir, echo)
    ok = all(e.get("success") for e in entries)
    echo(
        f"[demo] {'PASS' if ok else 'FAIL'}: {sum(bool(e.get('success')) for e in entries)}/"
        f"{len(entries)} runs reached the target in {time.monotonic() - start:.0f} s; "
        f"results in {out_dir}"
    )
    return 0 if ok else 1


def _add_frames(bag: Path, echo: Callable[[str], None]) -> None:
    """The link transforms into the run's bag (mrr_bringup.bag_frames), for Foxglove."""
    from mrr_bringup.bag_frames import add_frames_to_bag
    from mrr_bringup.recorder import BagError

    bag_dir = bag.parent if bag.suffix == ".mcap" else bag
    if not bag_dir.is_dir():
        return
    try:
        done = add_frames_to_bag(bag_dir)
    except BagError as exc:
        echo(f"[demo]   no transforms in {bag_dir.name}: {exc}")
        return
    for d in done:
        echo(f"[demo]   {d.path.name}: {d.skipped or f'{d.moving} transform messages added'}")


def _reports(entries: Sequence[dict[str, Any]], out_dir: Path, echo: Callable[[str], None]):
    try:
        from mrr_bringup import report
    except ImportError:
        echo("[demo] no report module (mrr_bringup.report); plots skipped")
        return
    for e in entries:
        bag = Path(e["bag"])
        bag_dir = bag.parent if bag.suffix == ".mcap" else bag
        if not bag_dir.is_dir():
            continue
        try:
            plots = report.build_report(bag_dir, out_dir / f"report_{e['name']}", progress=False)
            echo(f"[demo]   report_{e['name']}/: {len(plots)} plots")
        except Exception as exc:
            echo(f"[demo]   no report for {e['name']}: {type(exc).__name__}: {exc}")


def spec_dict(run: RunSpec) -> dict[str, Any]:
    """A run spec as plain data (for JSON)."""
    return asdict(run)
