"""Bring up a graph of node processes from a YAML description, as ``ros2 launch`` would.

The graph file lists processes; each names a package and executable (resolved through the ament
index like ``ros2 run``), and optionally a node name, namespace, ROS parameter files and
parameters, and extra arguments::

    processes:
      - name: shoulder                  # log prefix and default node name
        package: mrr_joint_driver
        executable: joint_driver
        namespace: /mrr                 # optional
        params_files: [$(find-pkg-share mrr_joint_driver)/config/arm_modules.yaml]
                                        # or relative to the graph file's directory
        parameters: {node_id: 2}        # optional, passed as -p name:=value
        arguments: []                   # optional, before --ros-args
        nice: -5                        # optional scheduling niceness (-20..19; < 0 needs root)
        realtime_priority: 50           # optional SCHED_FIFO 1..99 for the whole process
                                        # (root or CAP_SYS_NICE; refused: runs with `nice`)

Every executable is resolved before anything starts, so a typo fails fast. Output of every
process is prefixed with its name. Ctrl-C (or SIGTERM) stops all processes cleanly; if one
process exits on its own, the rest are stopped and the one that ended is named.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import IO, Any

import yaml
from mrr_ros_common.ament_run import resolve_executable
from mrr_ros_common.process_group import stop_process_groups

from mrr_bringup.exceptions import MrrError


class GraphConfigError(MrrError):
    """The graph file is missing or malformed; the message names the entry and field."""


#: The emulated CAN bus of a bring-up (UDP multicast, TTL 0) uses this port plus the ROS
#: domain id, so two bring-ups in two domains on one host never share a bus (python-can's
#: default 43113 would). 48000..48232: clear of the demo's per-run 44000..47999.
BUS_PORT_BASE = 48000
#: The nodes that open the emulated bus; each takes the port as its ``can.port`` parameter.
#: (``module_sim`` is not a node: started by hand, it takes ``--port``.)
_BUS_USERS = {
    ("mrr_sim", "sim"),
    ("mrr_joint_driver", "joint_driver"),
    ("mrr_joint_driver", "joint_driver_container"),
    ("mrr_arm_controller", "arm_controller"),
}


def domain_id(environ: dict[str, str] | None = None) -> int:
    """The ROS domain id in effect (``ROS_DOMAIN_ID``; 0 when unset, as in ROS).

    Raises:
        GraphConfigError: it is not an integer 0..232.
    """
    text = (os.environ if environ is None else environ).get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return 0
    if not text.isdigit() or int(text) > 232:
        raise GraphConfigError(f"ROS_DOMAIN_ID must be an integer 0..232, not '{text}'")
    return int(text)


def can_port_for_domain(domain: int) -> int:
    """The emulated bus's UDP port for ROS domain ``domain``."""
    return BUS_PORT_BASE + int(domain)


def with_can_port(specs: list[ProcessSpec], port: int) -> list[ProcessSpec]:
    """The graph with every node on the emulated bus (the sim, the drivers) on ``port``.

    The port is added after the process's own parameters, so it wins over a params file, as a
    later ``-p`` does on the command line.
    """
    return [
        replace(spec, parameters=(*spec.parameters, ("can.port", int(port))))
        if (spec.package, spec.executable) in _BUS_USERS
        else spec
        for spec in specs
    ]


#: Processes that take the robot description from an ``assembly`` parameter.
_DESCRIPTION_USERS = frozenset(
    {
        ("mrr_sim", "sim"),
        ("mrr_joint_driver", "joint_driver_container"),
        ("mrr_joint_driver", "joint_driver"),
        ("mrr_supervisor", "supervisor"),
        ("mrr_arm_controller", "arm_controller"),
        ("mrr_bringup", "robot_description"),
    }
)


def with_assembly(specs: list[ProcessSpec], assembly: str) -> list[ProcessSpec]:
    """The graph on another arm: every process that loads the description loads ``assembly``.

    The drivers' container then hosts that arm's CAN modules, the sim builds it, and the wrist
    node is left out when the arm has no DAUJ wrist (its joints then have drivers of their own).

    Raises:
        GraphConfigError: the assembly is unknown or malformed (the message lists the known ones).
    """
    import mrr_description

    try:
        arm = mrr_description.get_assembly(assembly)
    except mrr_description.DescriptionError as exc:
        raise GraphConfigError(f"--assembly: {exc}") from None
    has_dauj = any(m.module_type == "dauj_wrist" for m in arm.can_modules)
    out = []
    for spec in specs:
        if spec.package == "mrr_wrist" and not has_dauj:
            continue
        if (spec.package, spec.executable) in _DESCRIPTION_USERS:
            kept = tuple((k, v) for k, v in spec.parameters if k not in ("assembly", "modules"))
            out.append(replace(spec, parameters=(*kept, ("assembly", arm.name))))
        else:
            out.append(spec)
    return out


@dataclass(frozen=True)
class ProcessSpec:
    """One process of the graph."""

    name: str
    package: str
    executable: str
    namespace: str = ""
    params_files: tuple[Path, ...] = ()
    parameters: tuple[tuple[str, Any], ...] = ()
    arguments: tuple[str, ...] = ()
    remappings: tuple[tuple[str, str], ...] = ()
    nice: int | None = None
    realtime_priority: int = 0

    def command(self, executable_path: str) -> list[str]:
        """The argv that starts this process."""
        ros_args = ["-r", f"__node:={self.name}"]
        if self.namespace:
            ros_args += ["-r", f"__ns:={self.namespace}"]
        for src, dst in self.remappings:
            ros_args += ["-r", f"{src}:={dst}"]
        for path in self.params_files:
            ros_args += ["--params-file", str(path)]
        for key, value in self.parameters:
            ros_args += ["-p", f"{key}:={_param_text(value)}"]
        return [executable_path, *self.arguments, "--ros-args", *ros_args]


def _param_text(value: Any) -> str:
    """A parameter value as the command line's YAML syntax wants it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return str(value)


_FIND_PKG_SHARE = re.compile(r"^\$\(find-pkg-share ([A-Za-z0-9_]+)\)/(.+)$")


def _params_file(graph_file: Path, item: str, where: str) -> Path:
    """The file of a ``params_files`` entry.

    ``$(find-pkg-share <package>)/<path>`` is in the package's installed share directory, as
    in a ROS launch file; any other entry is relative to the graph file.
    """
    match = _FIND_PKG_SHARE.match(item)
    if match is None:
        return (graph_file.parent / item).resolve()
    package, rest = match.groups()
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory(package)) / rest
    except (PackageNotFoundError, ValueError):
        raise GraphConfigError(f"{where}: package '{package}' not found for {item}") from None


def load_graph(path: Path) -> list[ProcessSpec]:
    """Read and validate a graph file.

    Raises:
        GraphConfigError: the file is missing, is not YAML, or an entry is malformed.
    """
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError as exc:
        raise GraphConfigError(f"graph file not found: {path}") from exc
    except yaml.YAMLError as exc:
        raise GraphConfigError(f"{path} is not valid YAML: {exc}") from exc
    entries = data.get("processes") if isinstance(data, dict) else None
    if not isinstance(entries, list) or not entries:
        raise GraphConfigError(f"{path}: expected a non-empty list under 'processes'")
    specs: list[ProcessSpec] = []
    for index, entry in enumerate(entries):
        where = f"{path}: processes[{index}]"
        if not isinstance(entry, dict):
            raise GraphConfigError(f"{where} must be a mapping")
        unknown = set(entry) - {
            "name", "package", "executable", "namespace", "params_files", "parameters",
            "arguments", "remappings", "nice", "realtime_priority",
        }  # fmt: skip
        if unknown:
            raise GraphConfigError(f"{where}: unknown field(s) {', '.join(sorted(unknown))}")
        for key in ("package", "executable"):
            if not isinstance(entry.get(key), str) or not entry[key]:
                raise GraphConfigError(f"{where}: '{key}' must be a non-empty string")
        nice = entry.get("nice")
        if nice is not None and (not isinstance(nice, int) or not -20 <= nice <= 19):
            raise GraphConfigError(f"{where}: 'nice' must be an integer -20..19, not {nice!r}")
        priority = entry.get("realtime_priority", 0)
        if isinstance(priority, bool) or not isinstance(priority, int) or not 0 <= priority <= 99:
            raise GraphConfigError(
                f"{where}: 'realtime_priority' must be an integer 0..99 (0: off), not {priority!r}"
            )
        params_files = []
        for item in entry.get("params_files", []):
            file = _params_file(path, str(item), where)
            if not file.is_file():
                raise GraphConfigError(f"{where}: params file not found: {file}")
            params_files.append(file)
        specs.append(
            ProcessSpec(
                name=str(entry.get("name", entry["executable"])),
                package=entry["package"],
                executable=entry["executable"],
                namespace=str(entry.get("namespace", "")),
                params_files=tuple(params_files),
                parameters=tuple(dict(entry.get("parameters", {})).items()),
                arguments=tuple(str(a) for a in entry.get("arguments", [])),
                remappings=tuple(dict(entry.get("remappings", {})).items()),
                nice=nice,
                realtime_priority=priority,
            )
        )
    names = [spec.name for spec in specs]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise GraphConfigError(f"{path}: duplicate process names: {', '.join(duplicates)}")
    return specs


def _set_scheduling(spec: ProcessSpec, pid: int) -> None:
    """Apply the spec's niceness and real-time priority right after the start.

    Both are set on the main thread before the node starts its threads, which inherit them
    (Linux schedules threads; a new thread copies its creator's niceness and policy). A
    SCHED_FIFO process's executor, control or clock thread and middleware receive threads all
    preempt every SCHED_OTHER process when they wake (the recorder, the demo's evaluator, this
    process). Refused (no root, no ``CAP_SYS_NICE``): the process runs at normal priority,
    with a warning.
    """
    steps = []
    if spec.nice is not None:
        steps.append(
            (
                lambda: os.setpriority(os.PRIO_PROCESS, pid, int(spec.nice or 0)),
                f"cannot set nice {spec.nice} for '{spec.name}' (needs privilege)",
            )
        )
    if spec.realtime_priority:
        param = os.sched_param(spec.realtime_priority)
        steps.append(
            (
                lambda: os.sched_setscheduler(pid, os.SCHED_FIFO, param),
                f"cannot run '{spec.name}' at SCHED_FIFO {spec.realtime_priority} "
                "(needs root or CAP_SYS_NICE)",
            )
        )
    for apply, refusal in steps:
        try:
            apply()
        except PermissionError:
            print(f"[bringup] {refusal}; running it at normal priority", file=sys.stderr)
        except ProcessLookupError:
            return  # it already ended; first_exited() reports it


#: The executables of a graph that command the modules (the arm controller, or the old graph's).
COMMANDING_EXECUTABLES = frozenset(
    {"arm_controller", "joint_driver_container", "joint_driver", "wrist", "supervisor"}
)
#: What a commanding process prints once it has commanded its modules to hold on its way out.
HOLD_REPORT = "to hold before exit"


def death_report(
    ended_by: str,
    codes: dict[str, int | None],
    commanding: Sequence[str],
    held: Collection[str],
) -> str:
    """The bring-up's line when one process of the graph ended it (issue 22).

    It names the process and how it ended, says who commands the modules now, and what each
    of the others did as it was stopped: the commanding ones held their modules first.
    """
    code = codes.get(ended_by)
    how = f"exited with code {code}"
    if code is not None and code < 0:
        with contextlib.suppress(ValueError):
            how += f" ({signal.Signals(-code).name})"
    parts = [f"[bringup] process '{ended_by}' {how}"]
    if ended_by in commanding:
        parts.append(
            "nothing commands the modules it drove any more: their own watchdogs hold them, "
            "then brake"
        )
    rest = []
    for name, exit_code in codes.items():
        if name == ended_by:
            continue
        if name in commanding:
            did = "held its modules, then stopped" if name in held else "stopped, reporting no hold"
            rest.append(f"{name} {did} (exit {exit_code})")
        else:
            rest.append(f"{name} (exit {exit_code})")
    return "; ".join(parts) + "; stopped the rest" + (": " + ", ".join(rest) if rest else "")


@dataclass
class _Running:
    spec: ProcessSpec
    popen: subprocess.Popen
    reader: threading.Thread


@dataclass
class GraphResult:
    """How a bring-up ended."""

    exit_codes: dict[str, int | None]
    first_to_exit: str | None = None
    interrupted: bool = False

    @property
    def ok(self) -> bool:
        """True when the user stopped a healthy graph."""
        return self.interrupted and self.first_to_exit is None


@dataclass
class Graph:
    """A running graph of processes."""

    specs: list[ProcessSpec]
    log_dir: Path | None = None
    out: IO[str] = field(default_factory=lambda: sys.stdout)
    stop_timeout: float = 10.0
    _running: list[_Running] = field(default_factory=list)
    _lock: threading.Lock = field(default_factory=threading.Lock)
    #: processes that reported commanding their modules to hold on the way out
    _held: set[str] = field(default_factory=set)

    def start(self) -> None:
        """Resolve every executable, then start all processes in order."""
        resolved = [
            (spec, resolve_executable(spec.package, spec.executable)) for spec in self.specs
        ]
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        for spec, path in resolved:
            popen = subprocess.Popen(
                spec.command(path),
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                start_new_session=True,  # our own Ctrl-C handling forwards SIGINT in order
                env=dict(os.environ, PYTHONUNBUFFERED="1", RCUTILS_COLORIZED_OUTPUT="0"),
            )
            _set_scheduling(spec, popen.pid)
            reader = threading.Thread(target=self._pump, args=(spec.name, popen), daemon=True)
            reader.start()
            self._running.append(_Running(spec, popen, reader))

    def _pump(self, name: str, popen: subprocess.Popen) -> None:
        log = (self.log_dir / f"{name}.log").open("w") if self.log_dir else None
        assert popen.stdout is not None
        for raw in popen.stdout:
            line = raw.decode(errors="replace").rstrip("\n")
            if HOLD_REPORT in line:
                self._held.add(name)
            with self._lock:
                print(f"[{name}] {line}", file=self.out, flush=True)
            if log:
                log.write(line + "\n")
                log.flush()
        if log:
            log.close()

    def first_exited(self) -> str | None:
        """Name of a process that has ended, if any."""
        for run in self._running:
            if run.popen.poll() is not None:
                return run.spec.name
        return None

    def exited(self) -> list[str]:
        """Names of the processes that have ended, in start order."""
        return [run.spec.name for run in self._running if run.popen.poll() is not None]

    def pid(self, name: str) -> int | None:
        """The process id of the graph's process ``name`` while it runs (its process group's)."""
        for run in self._running:
            if run.spec.name == name and run.popen.poll() is None:
                return run.popen.pid
        return None

    def stop_processes(self, executables: set[str]) -> None:
        """Stop the processes running one of ``executables`` now, in turn (as :meth:`stop`)."""
        chosen = [r.popen for r in reversed(self._running) if r.spec.executable in executables]
        stop_process_groups(chosen, self.stop_timeout, in_turn=True)

    def stop(self) -> dict[str, int | None]:
        """SIGINT each in turn (reverse start order), SIGKILL one left after the timeout."""
        # in turn: the controller commands its modules to hold before the sim goes
        try:
            stop_process_groups(
                [run.popen for run in reversed(self._running)], self.stop_timeout, in_turn=True
            )
        finally:  # whatever failed above, no process of the graph outlives it
            for run in self._running:
                if run.popen.poll() is None:
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(run.popen.pid, signal.SIGKILL)
                    run.popen.wait()
        for run in self._running:
            run.reader.join(timeout=2.0)
        return {run.spec.name: run.popen.returncode for run in self._running}

    def run(
        self, until: threading.Event | None = None, duration: float | None = None
    ) -> GraphResult:
        """Start, supervise until interrupted, a process exits, ``until`` is set or time is up."""
        interrupted = threading.Event()
        previous = {
            sig: signal.signal(sig, lambda *_: interrupted.set())
            for sig in (signal.SIGINT, signal.SIGTERM)
        }
        ended_by: str | None = None
        try:
            self.start()
            deadline = None if duration is None else time.monotonic() + duration
            while not interrupted.is_set() and not (until and until.is_set()):
                ended_by = self.first_exited()
                if ended_by is not None:
                    break
                if deadline is not None and time.monotonic() > deadline:
                    break
                time.sleep(0.05)
        finally:
            codes = self.stop()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        if ended_by is not None:
            commanding = [
                r.spec.name for r in self._running if r.spec.executable in COMMANDING_EXECUTABLES
            ]
            with self._lock:
                print(
                    death_report(ended_by, codes, commanding, self._held),
                    file=self.out,
                    flush=True,
                )
        return GraphResult(codes, ended_by, interrupted.is_set())
