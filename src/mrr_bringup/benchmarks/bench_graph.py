"""Benchmark: the whole demo graph idling at the door (no goal); prints JSON.

Run inside the built environment::

    ./mrr exec -- python src/mrr_bringup/benchmarks/bench_graph.py --duration 30
    ./mrr exec -- python src/mrr_bringup/benchmarks/bench_graph.py --only sim,joint_drivers,wrist

Brings up ``config/graph.yaml`` as ``./mrr demo`` does for one run (the sim on the default door,
the arm controller or, with an older graph, the joint drivers, the wrist node and the supervisor,
and unless ``--no-recorder`` the recorder),
waits ``--warmup`` s, then measures for ``--duration`` s. Reported: CPU per process (/proc,
% of one core); the sim's measured real-time factor (from its /diagnostics, every sample of the
window); per joint driver the achieved cycle rate, late cycles in the window and the CAN
command-to-state latency p50/p99; the supervisor's cycle rate, late cycles and state-to-command
latency p50/p99 (its lifetime figures, from /diagnostics); the arm controller's loop (late
cycles in the window, compute p50/p99 of read + update + write); and a bare reference loop
(``mrr_ros_common.reference_loop``) in its own process for the same window, late cycles counted
by the same rule.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from mrr_bringup.bringup import Graph
from mrr_bringup.demo import RunSpec, _can_port, default_graph, graph_for_run
from mrr_ros_common.background import BackgroundNode
from mrr_sim.scenario import cart_placement

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (all its threads), s."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


class DiagnosticsLog:
    """Every /diagnostics status received, by name, with its receive time."""

    def __init__(self) -> None:
        self._background = BackgroundNode("bench_graph_monitor")
        self.samples: dict[str, list[tuple[float, dict[str, str]]]] = {}
        self.lock = threading.Lock()
        self._background.node.create_subscription(
            DiagnosticArray, "/diagnostics", self._on_diag, 50
        )

    def _on_diag(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        with self.lock:
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                self.samples.setdefault(status.name, []).append((now, values))

    def window(self, name: str, start: float, end: float) -> list[dict[str, str]]:
        """Samples of ``name`` received in [start, end]."""
        with self.lock:
            return [v for t, v in self.samples.get(name, []) if start <= t <= end]

    def close(self) -> None:
        """Stop spinning and shut the monitor's context down."""
        self._background.close()


def _float(values: dict[str, str], key: str) -> float:
    try:
        return float(values[key])
    except (KeyError, ValueError):
        return float("nan")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; JSON on stdout."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0, help="measured window, s")
    parser.add_argument("--warmup", type=float, default=15.0, help="before measuring, s")
    parser.add_argument("--config", type=Path, default=None, help="graph YAML")
    parser.add_argument("--no-recorder", action="store_true", help="leave the recorder out")
    parser.add_argument(
        "--only",
        default="",
        metavar="NAMES",
        help="comma-separated process names to bring up, e.g. sim,joint_drivers,wrist (the "
        "driver graph of the sim's real-time-factor target); default: all",
    )
    parser.add_argument(
        "--reference-rate", type=float, default=250.0, help="bare reference loop's rate, Hz"
    )
    parser.add_argument(
        "--reference-priority",
        type=int,
        default=60,
        help="bare reference loop's SCHED_FIFO priority (the arm controller's; 0: off)",
    )
    args = parser.parse_args(argv)
    os.environ["ROS_DOMAIN_ID"] = os.environ.get("ROS_DOMAIN_ID", "42")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    graph_file = args.config or default_graph()
    run = RunSpec("bench_graph", "force")
    with tempfile.TemporaryDirectory() as tmp:
        specs = graph_for_run(
            graph_file, run, Path(tmp) / "bag", _can_port(7), cart_placement(run.door)
        )
        if args.no_recorder:
            specs = [s for s in specs if s.executable != "recorder"]
        if args.only:
            wanted = {name.strip() for name in args.only.split(",") if name.strip()}
            unknown = wanted - {s.name for s in specs}
            if unknown:
                print(json.dumps({"error": f"no process {sorted(unknown)} in {graph_file}"}))
                return 2
            specs = [s for s in specs if s.name in wanted]
        log = (Path(tmp) / "graph.log").open("w")
        graph = Graph(specs, log_dir=Path(tmp) / "logs", out=log)
        monitor = DiagnosticsLog()
        try:
            graph.start()
            pids = {r.spec.name: r.popen.pid for r in graph._running}
            time.sleep(args.warmup)
            dead = graph.first_exited()
            if dead:
                print(json.dumps({"error": f"{dead} exited during warm-up"}))
                return 1
            reference = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "mrr_ros_common.reference_loop",
                    f"--rate={args.reference_rate}",
                    f"--duration={args.duration}",
                    f"--realtime-priority={args.reference_priority}",
                ],
                stdout=subprocess.PIPE,
                text=True,
            )
            t0 = time.monotonic()
            cpu0 = {name: cpu_seconds(pid) for name, pid in pids.items()}
            time.sleep(args.duration)
            t1 = time.monotonic()
            cpu1 = {name: cpu_seconds(pid) for name, pid in pids.items()}
            time.sleep(1.2)  # one more diagnostics period, so the last sample covers the window
            reference_out, _ = reference.communicate(timeout=30.0)
            dead = graph.first_exited()
        finally:
            monitor.close()
            graph.stop()
            log.close()
        window = t1 - t0
        result: dict = {
            "graph": str(graph_file),
            "duration_s": round(window, 1),
            "exited": dead,
            "cpu_percent": {n: round(100 * (cpu1[n] - cpu0[n]) / window, 1) for n in cpu0},
        }
        result["cpu_percent_total"] = round(sum(result["cpu_percent"].values()), 1)
        names = sorted(monitor.samples)
        sim_name = "mrr_sim: physics"
        sim = monitor.window(sim_name, t0, t1)
        rtf = [_float(v, "real_time_factor_measured") for v in sim]
        result["sim"] = {
            "status": sim_name,
            "rtf_samples": rtf,
            "rtf_min": min(rtf) if rtf else None,
            "rtf_mean": round(sum(rtf) / len(rtf), 3) if rtf else None,
            "rtf_median": statistics.median(rtf) if rtf else None,
            # samples within 1 % of real time; the others are seconds the host stalled in
            # (the pacer does not catch up more than 0.1 s, see mrr_sim.pybullet_sim.Pacer)
            "rtf_within_1pct": sum(abs(x - 1.0) <= 0.01 for x in rtf) / len(rtf) if rtf else None,
        }
        drivers = {}
        for name in names:
            if not name.endswith(": joint driver"):
                continue
            samples = monitor.window(name, t0, t1)
            if len(samples) < 2:
                drivers[name] = {"samples": len(samples)}
                continue
            first, last = samples[0], samples[-1]
            drivers[name.split("/", 1)[1].split(":")[0]] = {
                "cycle_rate_hz": _float(last, "cycle_rate_hz"),
                "late_cycles": int(_float(last, "late_cycles") - _float(first, "late_cycles")),
                "cycles": int(_float(last, "cycles") - _float(first, "cycles")),
                "latency_p50_ms": _float(last, "latency_p50_ms"),
                "latency_p99_ms": _float(last, "latency_p99_ms"),
                "module_lost": int(_float(last, "module_lost")),
                "bus_load": _float(last, "bus_load"),
                "mode": last.get("mode"),
            }
        result["drivers"] = drivers
        sup = monitor.window("mrr/supervisor: control cycle", t0, t1)
        if sup:
            last = sup[-1]
            first = sup[0]
            result["supervisor"] = {
                "control_rate_hz": _float(last, "control_rate_hz"),
                "late_cycles": int(_float(last, "late_cycles") - _float(first, "late_cycles")),
                "cycles": int(_float(last, "cycles") - _float(first, "cycles")),
                "latency_p50_ms": _float(last, "latency_p50_ms"),
                "latency_p99_ms": _float(last, "latency_p99_ms"),
                "stage": last.get("stage"),
            }
        loop = monitor.window("mrr/arm_controller: control loop", t0, t1 + 1.2)
        if len(loop) >= 2:
            first, last = loop[0], loop[-1]
            cycles = int(_float(last, "cycles") - _float(first, "cycles"))
            late = int(_float(last, "late_cycles") - _float(first, "late_cycles"))
            result["arm_controller"] = {
                "cycles": cycles,
                "late_cycles": late,
                "late_fraction": late / cycles if cycles else None,
                "rate_hz": _float(last, "rate_hz"),
                # compute (read + update + write) over the loop's last 5000 cycles
                **{
                    key: _float(last, key)
                    for key in (
                        "compute_p50_ms",
                        "compute_p99_ms",
                        "compute_max_ms",
                        "read_p50_ms",
                        "update_p50_ms",
                        "write_p50_ms",
                    )
                },
                "scheduling": last.get("scheduling"),
            }
        result["host_reference_loop"] = json.loads(reference_out) if reference_out else None
        result["diagnostic_names"] = names
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
