"""Benchmark: the CPU the live view adds to the graph at 250 Hz, with against without; JSON.

Run inside the built environment (a heavy run: hold the shared lock)::

    flock /tmp/mrr_heavy.lock ./mrr exec -- python src/mrr_bringup/benchmarks/bench_view.py

Brings up ``config/graph.yaml`` as ``./mrr demo`` does for one run (no recorder: it is not what
is measured), on a CAN port of its own, idle at the door with the drivers, the wrist and the
supervisor at 250 Hz. After ``--warmup`` s it measures, in one run of the graph, alternating
windows of ``--duration`` s: without the view; with the view (``mrr_bringup.view_node``) and a
Foxglove WebSocket client subscribed to what the shipped layout shows
(``mrr_bringup.foxglove_layout.LAYOUT_TOPICS``); with the view and a client subscribed to every
channel it advertises; ``--cycles`` times.
Reported per window: the CPU of the graph's processes and of the view (from /proc, % of one
core); and the view's cost: its own CPU plus the graph's change against the mean of the
windows without it, with the spread of the windows without it (the host's noise, other work on
the machine). The target: the mean cost and the view's own CPU under 10 % of one core with the
layout's client (``met``); the every-channel figures are reported beside it.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

from mrr_bringup.bringup import Graph
from mrr_bringup.commands.view import view_spec
from mrr_bringup.demo import RunSpec, default_graph, graph_for_run
from mrr_bringup.foxglove_client import FoxgloveClient
from mrr_bringup.foxglove_layout import LAYOUT_TOPICS
from mrr_sim.scenario import cart_placement

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_graph import cpu_seconds

TARGET_PCT = 10.0


def _cpu(graph: Graph) -> dict[str, float]:
    out = {}
    for run in graph._running:
        try:
            out[run.spec.name] = cpu_seconds(run.popen.pid)
        except (FileNotFoundError, ProcessLookupError):
            out[run.spec.name] = float("nan")
    return out


def _window(graph: Graph, view: Graph | None, duration: float) -> dict[str, float]:
    """CPU of the graph's processes and of the view over ``duration`` s, % of one core."""
    a, va, t0 = _cpu(graph), _cpu(view) if view else {}, time.monotonic()
    time.sleep(duration)
    b, vb, t1 = _cpu(graph), _cpu(view) if view else {}, time.monotonic()
    span = t1 - t0
    out = {name: 100.0 * (b[name] - a[name]) / span for name in a}
    out["graph_total"] = sum(out.values())
    out["view"] = 100.0 * (vb["view"] - va["view"]) / span if view else 0.0
    return out


class _Viewer:
    """A Foxglove client on its own thread, subscribed to ``topics`` (None: every channel)."""

    def __init__(self, port: int, topics: tuple[str, ...] | None) -> None:
        self.port = port
        self.topics = topics
        self.stop = threading.Event()
        self.counts: dict[str, int] = {}
        self.thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)
        self.thread.start()

    async def _run(self) -> None:
        deadline = time.monotonic() + 30.0
        while True:
            try:
                client = await FoxgloveClient(f"ws://127.0.0.1:{self.port}").__aenter__()
                break
            except OSError:
                if time.monotonic() > deadline:
                    return
                await asyncio.sleep(0.3)
        client.keep_payloads = False
        subscribed: set[str] = set()
        try:
            while not self.stop.is_set():
                new = [
                    t
                    for t in client.channels
                    if t not in subscribed and (self.topics is None or t in self.topics)
                ]
                if new:
                    await client.subscribe(new)
                    subscribed.update(new)
                await asyncio.sleep(0.5)
            self.counts = dict(client.counts)
        finally:
            await client.__aexit__(None, None, None)


def main() -> int:
    """Run the benchmark; print JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--warmup", type=float, default=15.0, help="s before measuring")
    parser.add_argument("--duration", type=float, default=12.0, help="s per window")
    parser.add_argument("--cycles", type=int, default=2, help="rounds of the three windows")
    parser.add_argument("--can-port", type=int, default=43225, help="CAN multicast UDP port")
    parser.add_argument("--port", type=int, default=8797, help="the view's WebSocket port")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        specs = [
            s
            for s in graph_for_run(
                default_graph(),
                RunSpec("bench_view", "force"),
                Path(tmp) / "bag",
                args.can_port,
                cart_placement(RunSpec("x", "force").door),
            )
            if s.executable != "recorder"
        ]
        log = (Path(tmp) / "graph.log").open("w")
        graph = Graph(specs, out=log)
        windows: list[tuple[str, dict[str, float], dict[str, int]]] = []
        try:
            graph.start()
            time.sleep(args.warmup)
            for _ in range(args.cycles):
                windows.append(("without", _window(graph, None, args.duration), {}))
                for kind, topics in (("layout", LAYOUT_TOPICS), ("all", None)):
                    view = Graph([view_spec(args.port)], out=log)
                    view.start()
                    viewer = _Viewer(args.port, topics)
                    time.sleep(8.0)  # the view discovers the topics, the client subscribes
                    try:
                        measured = _window(graph, view, args.duration)
                    finally:
                        viewer.stop.set()
                        viewer.thread.join(timeout=10.0)
                        view.stop()
                    windows.append((kind, measured, viewer.counts))
                    time.sleep(3.0)  # the view's DDS participant leaves the graph
            dead = graph.first_exited()
        finally:
            graph.stop()
            log.close()
    without = [w for kind, w, _ in windows if kind == "without"]
    base = statistics.fmean(w["graph_total"] for w in without)
    noise = statistics.pstdev(w["graph_total"] for w in without)
    result: dict = {
        "benchmark": "bench_view",
        "control_rate_hz": 250.0,
        "window_s": args.duration,
        "windows": [
            {
                "view": kind,
                "cpu_pct_of_one_core": {k: round(v, 1) for k, v in w.items()},
                "messages_received_by_client": counts,
            }
            for kind, w, counts in windows
        ],
        "graph_without_view_pct": round(base, 1),
        "graph_without_view_std_pct": round(noise, 1),
        "target_pct": TARGET_PCT,
        "process_exited": dead,
    }
    met = dead is None
    for kind in ("layout", "all"):
        runs = [w for k, w, _ in windows if k == kind]
        own = statistics.fmean(w["view"] for w in runs)
        cost = statistics.fmean(w["view"] + w["graph_total"] - base for w in runs)
        result[f"{kind}_view_process_pct"] = round(own, 1)
        result[f"{kind}_graph_change_pct"] = round(
            statistics.fmean(w["graph_total"] - base for w in runs), 1
        )
        result[f"{kind}_view_cost_pct"] = round(cost, 1)
        # the view's own process is measured directly; the graph's change is within its noise
        result[f"{kind}_met"] = own < TARGET_PCT and cost < TARGET_PCT
    result["met"] = met and result["layout_met"]
    print(json.dumps(result, indent=2))
    return 0 if result["met"] else 1


if __name__ == "__main__":
    sys.exit(main())
