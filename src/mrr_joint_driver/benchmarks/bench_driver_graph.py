"""Benchmark: six joint_driver processes and one module_sim at 250 Hz; prints JSON.

Run inside the built environment (own ROS domain, localhost-only discovery)::

    ./mrr exec -- python src/mrr_joint_driver/benchmarks/bench_driver_graph.py --duration 60

Every driver is switched to POSITION and fed a slow sine setpoint on ``~/command`` at 50 Hz. After
a warm-up, counters are read from ``/diagnostics`` at the start and the end of the measured
window. Reported per driver: achieved cycle rate, late cycles (a cycle started more than 1.5
periods after the previous one), CAN command-to-state latency p50/p99 (the driver's COMMAND
frame to the module's STATUS echoing its sequence, as timestamped by the driver's receive
thread), dropped/malformed frames; CPU per process from /proc; the bus load each driver
computed from the frames it saw (exact stuffed bit lengths), next to the worst-case figure.

Beside the drivers, for the same window, a bare reference loop runs in its own process: the
drivers' own periodic loop (``realtime.run_periodic``, same rate, same real-time priority) with
no work at all, counting late cycles by the same rule. Its late fraction is what the host
itself imposes (on a virtual machine, a vCPU that the hypervisor deschedules for tens of ms);
the drivers' figure above it is what the drivers add.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from mrr_model.modules import module_table
from mrr_protocol.bus_timing import worst_case_frame_bits
from mrr_ros_common.background import BackgroundNode
from mrr_ros_common.process_group import ProcessGroup
from std_srvs.srv import Trigger

from mrr_msgs.msg import ModuleCommand, ModuleState
from mrr_msgs.srv import SetMode

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process, s (from /proc/<pid>/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


class Monitor(BackgroundNode):
    """Collects the latest diagnostics of each driver; publishes commands."""

    def __init__(self, modules: list[str]) -> None:
        super().__init__("bench_monitor")
        self.latest: dict[str, dict[str, str]] = {}
        self.lock = threading.Lock()
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        self.publishers = {
            m: self.node.create_publisher(ModuleCommand, f"/mrr/{m}/command", 10) for m in modules
        }

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith("mrr/") and status.name.endswith(": joint driver"):
                module = status.name[4:].split(":")[0]
                values = {kv.key: kv.value for kv in status.values}
                # when the driver read these counters (its clock, at publication)
                stamp = msg.header.stamp
                values["stamp_s"] = repr(stamp.sec + stamp.nanosec * 1e-9)
                with self.lock:
                    self.latest[module] = values
                    self.latest[module]["_received"] = str(time.monotonic())

    def snapshot(self) -> dict[str, dict[str, str]]:
        """Latest diagnostics key/values per module."""
        with self.lock:
            return {k: dict(v) for k, v in self.latest.items()}

    def set_mode(self, name: str, mode: int, timeout: float = 10.0) -> SetMode.Response:
        """Call a SetMode service (raises TimeoutError if it does not answer)."""
        return self.call(SetMode, name, SetMode.Request(mode=mode), timeout)

    def trigger(self, name: str, timeout: float = 10.0) -> Trigger.Response | None:
        """Call a Trigger service; None if it did not answer within ``timeout`` s."""
        try:
            return self.call(Trigger, name, Trigger.Request(), timeout)
        except TimeoutError:
            return None


def _wait_diagnostics(monitor: Monitor, modules: list[str], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        snap = monitor.snapshot()
        if all(m in snap and snap[m].get("state_frames", "0") != "0" for m in modules):
            return
        time.sleep(0.1)
    raise RuntimeError(
        f"no diagnostics from all drivers within {timeout} s: {sorted(monitor.snapshot())}"
    )


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; prints one JSON document."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="measured window, s")
    parser.add_argument("--rate", type=float, default=250.0, help="driver cycle rate, Hz")
    parser.add_argument("--warmup", type=float, default=5.0, help="s before measuring")
    parser.add_argument("--port", type=int, default=0, help="udp_multicast port (0: random)")
    parser.add_argument(
        "--realtime-priority",
        type=int,
        default=50,
        help="drivers' realtime_priority parameter (SCHED_FIFO of the control thread; 0: off)",
    )
    parser.add_argument(
        "--sim-realtime-priority",
        type=int,
        default=60,
        help="module_sim's --realtime-priority (above the drivers, as firmware is; 0: off)",
    )
    parser.add_argument(
        "--module-timeout-cycles",
        type=int,
        default=50,
        help="drivers' host watchdog, cycles (the driver's default is 2, for a real-time host; "
        "this benchmark's 50 outlasts the vCPU stalls of a virtual machine, see "
        "host_reference_loop.longest_gap_ms, so that one stall does not fault a module and "
        "change the load being measured)",
    )
    parser.add_argument(
        "--module-watchdog-timeout",
        type=float,
        default=0.25,
        help="module-side watchdog the drivers configure, s (driver default 0.05; see above)",
    )
    parser.add_argument(
        "--sim-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="module_sim firmware override, e.g. watchdog_timeout=0.2",
    )
    args = parser.parse_args(argv)

    modules = list(module_table())
    port = args.port or random.randrange(20000, 50000)
    log_dir = Path(tempfile.mkdtemp(prefix="bench_driver_graph_"))
    group = ProcessGroup(log_dir=log_dir, env=dict(os.environ))
    monitor = None
    try:
        sim_args = ["--arm", "--port", str(port)]
        if args.sim_realtime_priority:
            sim_args += ["--realtime-priority", str(args.sim_realtime_priority)]
        for item in args.sim_set:
            sim_args += ["--set", item]
        sim = group.start("mrr_sim", "module_sim", *sim_args, name="module_sim")
        drivers = {}
        for module in modules:
            drivers[module] = group.start(
                "mrr_joint_driver",
                "joint_driver",
                "--ros-args",
                "-r",
                "__ns:=/mrr",
                "-r",
                f"__node:={module}",
                "-p",
                f"can.port:={port}",
                "-p",
                f"control_rate:={args.rate}",
                "-p",
                "latency_window:=1000000",
                "-p",
                f"module_timeout_cycles:={args.module_timeout_cycles}",
                "-p",
                f"module_watchdog_timeout:={args.module_watchdog_timeout}",
                "-p",
                f"realtime_priority:={args.realtime_priority}",
                name=f"driver_{module}",
            )
        monitor = Monitor(modules)
        _wait_diagnostics(monitor, modules, timeout=60.0)
        time.sleep(2.0)  # let the start-up of seven processes on two cores settle
        refused = {}
        for module in modules:
            for _attempt in range(5):
                response = monitor.set_mode(f"/mrr/{module}/set_mode", ModuleState.MODE_POSITION)
                if response.success:
                    refused.pop(module, None)
                    break
                fault = monitor.snapshot().get(module, {}).get("fault_message", "")
                refused[module] = f"{response.message} ({fault})"
                # a start-up stall may have faulted the pair: clear it and retry
                monitor.trigger(f"/mrr/{module}/clear_fault")
                time.sleep(0.5)
        stop = threading.Event()

        def feed() -> None:
            start = time.monotonic()
            while not stop.is_set():
                t = time.monotonic() - start
                for i, module in enumerate(modules):
                    spec = module_table()[module]
                    centre = 0.5 * (spec.position_min + spec.position_max)
                    setpoint = centre + 0.2 * math.sin(2 * math.pi * 0.2 * t + i)
                    monitor.publishers[module].publish(ModuleCommand(setpoint=setpoint))
                stop.wait(0.02)

        feeder = threading.Thread(target=feed, daemon=True)
        feeder.start()
        time.sleep(args.warmup)
        pids = {"module_sim": sim.popen.pid} | {
            f"driver_{m}": p.popen.pid for m, p in drivers.items()
        }
        reference = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "mrr_ros_common.reference_loop",
                f"--rate={args.rate}",
                f"--duration={args.duration}",
                f"--realtime-priority={args.realtime_priority}",
            ],
            stdout=subprocess.PIPE,
            text=True,
        )
        cpu0 = {name: cpu_seconds(pid) for name, pid in pids.items()}
        diag0 = monitor.snapshot()
        t0 = time.monotonic()
        time.sleep(args.duration)
        elapsed = time.monotonic() - t0
        cpu1 = {name: cpu_seconds(pid) for name, pid in pids.items()}
        time.sleep(1.2)  # one more diagnostics period so the end snapshot covers the window
        diag1 = monitor.snapshot()
        reference_out, _ = reference.communicate(timeout=30.0)
        stop.set()
        feeder.join(timeout=1.0)
        per_driver = {}
        for module in modules:
            a, b = diag0[module], diag1[module]
            cycles = int(b["cycles"]) - int(a["cycles"])
            late = int(b["late_cycles"]) - int(a["late_cycles"])
            per_driver[module] = {
                "cycles": cycles,
                "cycle_rate_hz": cycles / (float(b["stamp_s"]) - float(a["stamp_s"])),
                "late_cycles": late,
                "late_fraction": late / cycles if cycles else None,
                "latency_p50_ms": float(b["latency_p50_ms"]),
                "latency_p99_ms": float(b["latency_p99_ms"]),
                "dropped_frames": int(b["dropped_frames"]) - int(a["dropped_frames"]),
                "malformed_frames": int(b["malformed_frames"]) - int(a["malformed_frames"]),
                "module_lost": int(b["module_lost"]) - int(a["module_lost"]),
                "module_faults": int(b["module_faults"]) - int(a["module_faults"]),
                "bus_load": float(b["bus_load"]),
                "mode": b["mode"],
                "fault_message": b.get("fault_message", ""),
            }
        total_cycles = sum(d["cycles"] for d in per_driver.values())
        total_late = sum(d["late_cycles"] for d in per_driver.values())
        worst_case = len(modules) * args.rate * 3 * worst_case_frame_bits(8) / 1e6
        result = {
            "benchmark": "bench_driver_graph",
            "drivers": len(modules),
            "rate_hz": args.rate,
            "settings": {
                "module_timeout_cycles": args.module_timeout_cycles,
                "module_watchdog_timeout_s": args.module_watchdog_timeout,
                "driver_realtime_priority": args.realtime_priority,
                "sim_realtime_priority": args.sim_realtime_priority,
                "sim_set": args.sim_set,
            },
            "duration_s": elapsed,
            "cpu_count": os.cpu_count(),
            "load_average_1min_end": os.getloadavg()[0],
            "cycle_rate_hz_mean": sum(d["cycle_rate_hz"] for d in per_driver.values())
            / len(per_driver),
            "late_cycles_total": total_late,
            "late_fraction": total_late / total_cycles if total_cycles else None,
            "latency_p50_ms_max": max(d["latency_p50_ms"] for d in per_driver.values()),
            "latency_p99_ms_max": max(d["latency_p99_ms"] for d in per_driver.values()),
            "bus_load_measured": sum(d["bus_load"] for d in per_driver.values()) / len(per_driver),
            "bus_load_worst_case": worst_case,
            "cpu_percent": {name: 100.0 * (cpu1[name] - cpu0[name]) / elapsed for name in pids},
            "host_reference_loop": json.loads(reference_out),
            "set_mode_refused": refused,
            "per_driver": per_driver,
            "logs": str(log_dir),
        }
        print(json.dumps(result, indent=2))
        return 0
    except (RuntimeError, TimeoutError) as exc:
        print(
            json.dumps({"benchmark": "bench_driver_graph", "error": str(exc), "logs": str(log_dir)})
        )
        return 1
    finally:
        if monitor is not None:
            monitor.close()
        group.stop()


if __name__ == "__main__":
    sys.exit(main())
