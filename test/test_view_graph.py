"""The live view: `mrr bringup --view` with the whole graph, a Foxglove WebSocket client.

The client speaks the Foxglove WebSocket protocol with ``websockets`` (mrr_bringup.foxglove_client)
and decodes what it receives from the advertised schemas, as the Foxglove app does. The graph
runs on a CAN port of its own (UDP multicast, TTL 0) and is stopped, process group and all, even
when the test fails.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from mrr_bringup.foxglove_client import FoxgloveClient, decoder_for

pytestmark = pytest.mark.graph

ROOT = Path(__file__).resolve().parent.parent
CAN_PORT = 43224
STARTUP = 90.0  # s for the graph to come up and its topics to be advertised
WANTED = ("/joint_states", "/mrr/tf", "/robot_description", "/sim/door")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _graph_file(tmp_path: Path) -> Path:
    """The installed graph.yaml on this test's CAN port, without the recorder."""
    config = Path(get_package_share_directory("mrr_bringup")) / "config"
    graph = yaml.safe_load((config / "graph.yaml").read_text())
    processes = []
    for entry in graph["processes"]:
        if entry["executable"] == "recorder":
            continue
        entry["params_files"] = [
            f if f.startswith("$(") else str(config / f) for f in entry.get("params_files", [])
        ]
        params = entry.setdefault("parameters", {})
        if entry["package"] == "mrr_sim":
            params["can.extra_args"] = "'" + json.dumps({"hop_limit": 0, "port": CAN_PORT}) + "'"
        elif entry["package"] == "mrr_joint_driver":
            params["can.port"] = CAN_PORT
        processes.append(entry)
    path = tmp_path / "graph.yaml"
    path.write_text(yaml.safe_dump({"processes": processes}))
    return path


@pytest.fixture
def bringup(tmp_path: Path):
    port = _free_port()
    log = (tmp_path / "bringup.log").open("w")
    proc = subprocess.Popen(
        [str(ROOT / "mrr"), "bringup", "--view", "--port", str(port),
         "--config", str(_graph_file(tmp_path))],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
        env=dict(os.environ, MRR_SKIP_SETUP="1"),
    )  # fmt: skip
    try:
        yield port, proc, tmp_path / "bringup.log"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        log.close()


async def _connect(port: int, deadline: float) -> FoxgloveClient:
    while True:
        try:
            client = FoxgloveClient(f"ws://127.0.0.1:{port}")
            return await client.__aenter__()
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.5)


async def _scenario(port: int, proc: subprocess.Popen, log: Path) -> None:
    deadline = time.monotonic() + STARTUP
    client = await _connect(port, deadline)
    try:
        advertised = await client.wait_for(
            lambda: all(t in client.channels for t in WANTED) or proc.poll() is not None,
            max(deadline - time.monotonic(), 1.0),
        )
        assert advertised and proc.poll() is None, (
            f"advertised {sorted(client.channels)}; log tail: {log.read_text()[-2000:]}"
        )
        assert client.server_info["name"] == "mrr"
        subscribed = time.monotonic()
        await client.subscribe(WANTED)
        got_all = await client.wait_for(lambda: all(client.first(t) for t in WANTED), 5.0)
        assert got_all, f"within 5 s: {sorted({r.topic for r in client.received})}"
        for topic in WANTED:
            first = client.first(topic)
            assert first.at - subscribed < 5.0
            msg = decoder_for(client.channels[topic])(first.payload)
            if topic == "/joint_states":
                assert "waist" in msg.name and len(msg.position) == len(msg.name)
            elif topic == "/mrr/tf":
                assert msg.transforms and all(t.parent_frame_id for t in msg.transforms)
            elif topic == "/robot_description":
                assert "<robot" in msg.data and 'name="thesis_arm"' in msg.data
            else:
                assert -0.1 < msg.angle < 2.0
        # the transforms come at the view's rate (30 Hz: a viewer's, not the control rate),
        # the joint-driven ones, the cart (world -> cart) and the door together
        n0 = sum(r.topic == "/mrr/tf" for r in client.received)
        await asyncio.sleep(2.0)
        rate = (sum(r.topic == "/mrr/tf" for r in client.received) - n0) / 2.0
        assert 20.0 < rate < 45.0, f"/mrr/tf at {rate:.0f} Hz"
        tf = decoder_for(client.channels["/mrr/tf"])(
            [r for r in client.received if r.topic == "/mrr/tf"][-1].payload
        )
        moving = {(t.parent_frame_id, t.child_frame_id) for t in tf.transforms}
        assert {("world", "cart"), ("world", "door"), ("cart", "waist_link")} <= moving
        # mode switching through the server's services: a bad request is refused with the reason
        await client.wait_for(lambda: "/mrr/waist/set_mode" in client.services, 5.0)
        reply = await client.call("/mrr/waist/set_mode", {"mode": "fly"})
        assert reply == {"success": False, "message": reply["message"]}
        assert "unknown mode 'fly'" in reply["message"]
        reply = await client.call("/mrr/waist/set_mode", {"mode": "position"})
        assert reply is not None and isinstance(reply["success"], bool) and reply["message"]
    finally:
        await client.__aexit__(None, None, None)

    # a client that connects late still gets the description and the static transforms
    late = await _connect(port, time.monotonic() + 10.0)
    try:
        topics = ("/robot_description", "/mrr/tf_static")
        await late.wait_for(lambda: all(t in late.channels for t in topics), 5.0)
        await late.subscribe(topics)
        assert await late.wait_for(lambda: all(late.first(t) for t in topics), 5.0)
        static = decoder_for(late.channels["/mrr/tf_static"])(late.first("/mrr/tf_static").payload)
        pairs = {(t.parent_frame_id, t.child_frame_id) for t in static.transforms}
        assert ("cart", "mrr_base") in pairs and ("gripper_roll_link", "tool") in pairs
        assert ("mrr_base", "cart") not in pairs  # the cart hangs from world, mrr_base from it
        urdf = decoder_for(late.channels["/robot_description"])(
            late.first("/robot_description").payload
        )
        assert "<robot" in urdf.data
    finally:
        await late.__aexit__(None, None, None)


def test_the_view_serves_the_running_graph(bringup) -> None:
    port, proc, log = bringup
    asyncio.run(_scenario(port, proc, log))
    assert proc.poll() is None  # nothing of the graph died on the way
