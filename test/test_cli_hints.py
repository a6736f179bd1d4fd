"""Every command the tool suggests works when pasted.

Each test provokes the message, takes the suggested command out of it as printed, runs it in
a shell from the checkout as a user pasting it would, and checks that it does what it says.
(The hints of a running graph, `./mrr topics` and the running modules, are in
test_cli_graph.py.)
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ENV = dict(os.environ, MRR_SKIP_SETUP="1")


def can_port_for_domain(domain: int) -> int:
    """The bus port of `./mrr bringup` in ``domain`` (imported late: the module is under test)."""
    from mrr_bringup.bringup import can_port_for_domain as port_of

    return port_of(domain)


def _mrr(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(ROOT / "mrr"), *args], capture_output=True, text=True, timeout=120, check=False,
        env=ENV, cwd=ROOT,
    )  # fmt: skip


def _paste(hint: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["bash", "-c", hint], capture_output=True, text=True, timeout=120, check=False,
        env=ENV, cwd=ROOT,
    )  # fmt: skip


def _hint(text: str) -> str:
    found = re.findall(r"`([^`]+)`", text)
    assert found, f"no hint in {text!r}"
    return found[-1]


def _unfinalised_bag(path: Path) -> Path:
    """A bag directory whose only file a killed recorder left without its summary."""
    from mrr_bringup.recorder import BagWriter
    from mrr_bringup.rosbag2_schema import QosProfile
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    live = path.parent / (path.name + "_live")
    writer = BagWriter(live, chunk_size=1 << 20)
    writer.add_topic("/chatter", "std_msgs/msg/String", [QosProfile()])
    for i in range(120):
        writer.write("/chatter", serialize_message(String(data=f"m{i}")), 1_000_000 + i * 1000)
        if i == 99:
            writer.flush()
    path.mkdir(parents=True)
    shutil.copy(writer.current_file, path / f"{path.name}_0.mcap")  # what SIGKILL leaves
    writer.close()
    return path


@pytest.mark.parametrize("given", ["file", "directory"])
def test_bag_info_recovery_hint_works_when_pasted(tmp_path: Path, given: str) -> None:
    bag = _unfinalised_bag(tmp_path / "trunc")
    target = bag / "trunc_0.mcap" if given == "file" else bag
    refused = _mrr("bag-info", str(target))
    assert refused.returncode == 1 and "Traceback" not in refused.stderr
    hint = _hint(refused.stderr)
    assert shlex.split(hint)[1:] == ["bag-info", "--recover", str(target)]
    pasted = _paste(hint)
    assert pasted.returncode == 0, pasted.stderr
    assert "recovered trunc_0.mcap: 100 messages" in pasted.stdout
    assert _mrr("bag-info", str(target)).returncode == 0


def test_report_recovery_hint_works_when_pasted(tmp_path: Path) -> None:
    bag = _unfinalised_bag(tmp_path / "run")
    refused = _mrr("report", str(bag), "-o", str(tmp_path / "report"))
    assert refused.returncode == 1 and "Traceback" not in refused.stderr
    pasted = _paste(_hint(refused.stderr))
    assert pasted.returncode == 0, pasted.stderr
    assert "recovered run_0.mcap" in pasted.stdout


@pytest.mark.graph
def test_identified_friction_file_loads_through_the_parameter_named(
    tmp_path: Path, process_group, isolated_ros_env
) -> None:
    output = tmp_path / "friction_mrr2.yaml"
    ident = _mrr(
        "experiment", "identify-friction", "--module", "mrr2", "--trials", "1",
        "--output", str(output),
    )  # fmt: skip
    assert ident.returncode == 0, ident.stderr
    line = next(ln for ln in ident.stdout.splitlines() if ln.startswith("wrote "))
    assert "friction_params_file" not in line
    ros_args = shlex.split(line.split(": ", 1)[1])
    assert ros_args == ["--ros-args", "-p", f"friction_file:={output.resolve()}"]
    port = f"can.port:={can_port_for_domain(int(isolated_ros_env))}"

    def driver(name: str, args: list[str]):
        return process_group.start(
            "mrr_joint_driver", "joint_driver", *args, "-r", "__ns:=/mrr", "-r",
            f"__node:={name}", "-p", "module_type:=mrr2", "-p", "node_id:=3", "-p", port,
            name=name,
        )  # fmt: skip

    loaded = driver("elbow", ros_args)
    broken = tmp_path / "broken.yaml"
    broken.write_text("friction: {positive: 3}\n")
    refused = driver("elbow_bad", ["--ros-args", "-p", f"friction_file:={broken}"])
    deadline = time.monotonic() + 30
    while refused.alive() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not refused.alive() and "friction_file" in refused.output()  # the check can fail
    time.sleep(2.0)
    assert loaded.alive(), loaded.output()
    assert "driver for module" in loaded.output() and "friction_file" not in loaded.output()
