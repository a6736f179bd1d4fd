"""No-loss check of the recorder at the demo's topic rates; prints JSON.

Run inside the built environment::

    ./mrr exec -- python src/mrr_bringup/benchmarks/bench_recorder_no_loss.py --duration 60

Starts the ``recorder`` executable (resolved as ``ros2 run`` does) with the demo's own params
file (``config/recorder.yaml``: the topics the report needs), then publishes from this process
every topic of that selection at the rate and with the QoS the demo graph publishes it:

* ``/mrr/<module>/state`` (six ``ModuleState``), ``/mrr/wrist/state``, ``/joint_states`` and
  ``/mrr/supervisor/wrench_command`` at 250 Hz (the drivers' and supervisor's control rate);
* ``/sim/door`` and ``/sim/cart_pose`` at 100 Hz (the sim's ``truth_rate``);
* ``/diagnostics`` at 9 Hz (nine 1 Hz statuses in the graph);
* ``/robot_description`` once, latched.

Every publish is counted per topic. After ``--duration`` s (and a 1 s drain) the recorder gets
SIGINT, and the bag is read back with the mcap reader: recorded against published per topic,
and the recorder's CPU share over the run (/proc). Exit status 0 only if nothing was lost.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
MODULES = ("waist", "shoulder", "elbow", "wrist_m1", "wrist_m3", "gripper_roll")


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def _publishers(node):
    """(topic, publisher, message factory, period in ticks of 4 ms) for the demo's topics."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from sensor_msgs.msg import JointState

    from mrr_msgs.msg import DoorState, ModuleState, WristState
    from mrr_ros_common import DIAGNOSTICS_QOS, LATEST_BEST_EFFORT, LATEST_RELIABLE

    def module_state(name):
        return lambda: ModuleState(module=name, position=0.1, velocity=0.0, torque=1.0)

    joints = ["waist", "shoulder", "elbow", "wrist_yaw", "wrist_pitch", "gripper_roll"]
    table = [
        (f"/mrr/{m}/state", ModuleState, LATEST_BEST_EFFORT, module_state(m), 1) for m in MODULES
    ]
    table += [
        (
            "/mrr/wrist/state",
            WristState,
            LATEST_RELIABLE,
            lambda: WristState(joint_names=joints[3:5], position=[0.0, 0.0]),
            1,
        ),
        (
            "/joint_states",
            JointState,
            LATEST_RELIABLE,
            lambda: JointState(
                name=joints, position=[0.0] * 6, velocity=[0.0] * 6, effort=[0.0] * 6
            ),
            1,
        ),
        ("/mrr/supervisor/wrench_command", WrenchStamped, LATEST_RELIABLE, WrenchStamped, 1),
        ("/sim/door", DoorState, LATEST_BEST_EFFORT, DoorState, 2.5),
        ("/sim/cart_pose", PoseStamped, LATEST_BEST_EFFORT, PoseStamped, 2.5),
        (
            "/diagnostics",
            DiagnosticArray,
            DIAGNOSTICS_QOS,
            lambda: DiagnosticArray(status=[DiagnosticStatus(name="bench")]),
            250 / 9,
        ),
    ]
    return [
        (topic, node.create_publisher(msg_type, topic, qos), make, every)
        for topic, msg_type, qos, make, every in table
    ]


def run(duration: float, out_dir: Path) -> dict:
    """Record the demo's topics for ``duration`` s; published and recorded counts per topic."""
    import rclpy
    from ament_index_python.packages import get_package_share_directory
    from mcap.reader import make_reader
    from mrr_bringup.ament_run import resolve_executable
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    params = Path(get_package_share_directory("mrr_bringup")) / "config" / "recorder.yaml"
    bag = out_dir / "no_loss"
    proc = subprocess.Popen(
        [
            resolve_executable("mrr_bringup", "recorder"),
            "--ros-args",
            "--params-file",
            str(params),
            "-p",
            f"output:={bag}",
            "--log-level",
            "warn",
        ],
        start_new_session=True,
        stdout=sys.stderr,  # its closing line must not mix with the JSON on stdout
    )
    rclpy.init()
    node = rclpy.create_node("bench_no_loss_publisher")
    latched = QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    description = node.create_publisher(String, "/robot_description", latched)
    pubs = _publishers(node)
    published: Counter[str] = Counter()
    try:
        description.publish(String(data="<robot name='bench'/>"))
        published["/robot_description"] += 1
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and any(
            p.get_subscription_count() == 0 for _, p, _, _ in pubs
        ):
            if proc.poll() is not None:
                raise SystemExit(f"bench: the recorder exited with {proc.returncode}")
            time.sleep(0.1)
        if any(p.get_subscription_count() == 0 for _, p, _, _ in pubs):
            raise SystemExit("bench: the recorder did not subscribe to every topic within 30 s")
        time.sleep(0.5)
        cpu0 = _cpu_seconds(proc.pid)
        t0 = time.monotonic()
        tick = 0
        late_ticks = 0
        next_due = {topic: 0.0 for topic, _, _, _ in pubs}
        while True:
            due = t0 + tick * 0.004
            now = time.monotonic()
            if now - due > duration + 0.004 or due - t0 >= duration:
                break
            if due > now:
                time.sleep(due - now)
            elif now - due > 0.004:
                late_ticks += 1
            for topic, pub, make, every in pubs:
                if tick >= next_due[topic]:
                    pub.publish(make())
                    published[topic] += 1
                    next_due[topic] += every
            tick += 1
        wall = time.monotonic() - t0
        time.sleep(1.0)  # the recorder drains every 20 ms and flushes every 1 s
        cpu = _cpu_seconds(proc.pid) - cpu0
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
        node.destroy_node()
        rclpy.shutdown()
    recorded: Counter[str] = Counter()
    for path in sorted(bag.glob("*.mcap")):
        with path.open("rb") as f:
            for _schema, channel, _message in make_reader(f).iter_messages():
                recorded[channel.topic] += 1
    topics = {
        t: {"published": published[t], "recorded": recorded[t], "lost": published[t] - recorded[t]}
        for t in sorted(published)
    }
    lost = sum(v["lost"] for v in topics.values())
    return {
        "duration_s": round(wall, 2),
        "publisher_late_ticks": late_ticks,
        "published": sum(published.values()),
        "recorded": sum(recorded.values()),
        "lost": lost,
        "extra": sorted(set(recorded) - set(published)),
        "recorder_cpu_percent": round(100.0 * cpu / wall, 1),
        "recorder_exit_code": proc.returncode,
        "topics": topics,
    }


def main() -> None:
    """Run the check and print the JSON result."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of publishing")
    parser.add_argument("--keep", type=Path, default=None, help="write the bag here and keep it")
    args = parser.parse_args()
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
        result = run(args.duration, args.keep)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            result = run(args.duration, Path(tmp))
    print(json.dumps(result, indent=1))
    sys.exit(0 if result["lost"] == 0 and not result["extra"] else 1)


if __name__ == "__main__":
    main()
