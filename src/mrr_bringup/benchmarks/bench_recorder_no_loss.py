"""No-loss check of the recorder at what a user records; prints JSON.

Run inside the built environment::

    ./mrr exec -- python src/mrr_bringup/benchmarks/bench_recorder_no_loss.py --duration 20

Two scenarios, each with its own ``recorder`` executable (resolved as ``ros2 run`` does) and the
recorder's default QoS choice (depth ``queue_depth``, reliability adapted to the offers):

* ``graph_500hz``: the demo's params file (``config/recorder.yaml``: the topics the report
  needs), every topic of that selection published from this process with the QoS the graph
  publishes it, at the rates of a 500 Hz control graph:

  * ``/mrr/<module>/state`` (six ``ModuleState``), ``/mrr/wrist/state``, ``/joint_states`` and
    ``/mrr/supervisor/wrench_command`` at 500 Hz;
  * ``/sim/door`` and ``/sim/cart_pose`` at 100 Hz (the sim's ``truth_rate``);
  * ``/diagnostics`` at 9 Hz (nine 1 Hz statuses in the graph);
  * ``/robot_description`` once, latched.

* ``one_topic_5000``: ``/bench/fast`` (``sensor_msgs/JointState``, six joints) at 5,000 msgs/s
  with rclpy's default QoS (reliable, keep-last 10, volatile), five messages every 1 ms tick.

Every publish is counted per topic. After ``--duration`` s (and a 1 s drain) the recorder gets
SIGINT, and the bag is read back with the mcap reader: recorded against published per topic,
the recorder's own loss report (metadata.yaml ``custom_data``), its CPU share over the run and
its peak resident memory (/proc). Exit status 0 only if nothing was lost in any scenario.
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


TICK_S = 0.002  # the 500 Hz graph's control period


def _graph_publishers(node):
    """(topic, publisher, message factory, period in 2 ms ticks) for the 500 Hz graph."""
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
        ("/sim/door", DoorState, LATEST_BEST_EFFORT, DoorState, 5),
        ("/sim/cart_pose", PoseStamped, LATEST_BEST_EFFORT, PoseStamped, 5),
        (
            "/diagnostics",
            DiagnosticArray,
            DIAGNOSTICS_QOS,
            lambda: DiagnosticArray(status=[DiagnosticStatus(name="bench")]),
            500 / 9,
        ),
    ]
    return [
        (topic, node.create_publisher(msg_type, topic, qos), make, every)
        for topic, msg_type, qos, make, every in table
    ]


def _fast_publishers(node):
    """The one-topic scenario: /bench/fast at 5,000 msgs/s (5 per 1 ms), default QoS."""
    from sensor_msgs.msg import JointState

    names = ["waist", "shoulder", "elbow", "wrist_yaw", "wrist_pitch", "gripper_roll"]
    pub = node.create_publisher(JointState, "/bench/fast", 10)  # rclpy's default QoS

    def make():
        return JointState(name=names, position=[0.1] * 6, velocity=[0.0] * 6, effort=[0.0] * 6)

    return [("/bench/fast", pub, make, 0.2)]  # five per 1 ms tick


SCENARIOS = {
    # name: (publisher table, tick s, recorder arguments beyond the output)
    "graph_500hz": (_graph_publishers, TICK_S, "params"),
    "one_topic_5000": (_fast_publishers, 0.001, "topics:=['/bench/fast']"),
}


def _peak_rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return round(int(line.split()[1]) / 1024, 1)
    return 0.0


def run(scenario: str, duration: float, out_dir: Path) -> dict:
    """Record one scenario for ``duration`` s; published, recorded and reported-lost counts."""
    import rclpy
    from ament_index_python.packages import get_package_share_directory
    from mcap.reader import make_reader
    from mrr_bringup.recording_loss import loss_from_custom_data
    from mrr_bringup.rosbag2_schema import BagMetadata
    from mrr_ros_common.ament_run import resolve_executable
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    table, tick_s, selection = SCENARIOS[scenario]
    bag = out_dir / scenario
    if selection == "params":
        params = Path(get_package_share_directory("mrr_bringup")) / "config" / "recorder.yaml"
        select = ["--params-file", str(params)]
    else:
        select = ["-p", selection]
    proc = subprocess.Popen(
        [
            resolve_executable("mrr_bringup", "recorder"),
            "--ros-args",
            *select,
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
    pubs = table(node)
    published: Counter[str] = Counter()
    if scenario == "graph_500hz":
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        description = node.create_publisher(String, "/robot_description", latched)
        description.publish(String(data="<robot name='bench'/>"))
        published["/robot_description"] += 1
    try:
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
            due = t0 + tick * tick_s
            now = time.monotonic()
            if now - due > duration + tick_s or due - t0 >= duration:
                break
            if due > now:
                time.sleep(due - now)
            elif now - due > tick_s:
                late_ticks += 1
            for topic, pub, make, every in pubs:
                while tick >= next_due[topic]:
                    pub.publish(make())
                    published[topic] += 1
                    next_due[topic] += every
            tick += 1
        wall = time.monotonic() - t0
        time.sleep(1.0)  # the recorder drains every 20 ms and flushes every 1 s
        cpu = _cpu_seconds(proc.pid) - cpu0
        rss = _peak_rss_mb(proc.pid)
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
        node.destroy_node()
        rclpy.shutdown()
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    recorded: Counter[str] = Counter()
    own_diagnostics = 0  # the recorder's own /diagnostics, recorded too: not ours to count
    for path in sorted(bag.glob("*.mcap")):
        with path.open("rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages():
                if channel.topic == "/diagnostics":
                    array = deserialize_message(message.data, DiagnosticArray)
                    if all(s.name.startswith("mrr_recorder") for s in array.status):
                        own_diagnostics += 1
                        continue
                recorded[channel.topic] += 1
    report = loss_from_custom_data(
        BagMetadata.from_yaml((bag / "metadata.yaml").read_text()).custom_data
    )
    topics = {
        t: {
            "published": published[t],
            "recorded": recorded[t],
            "lost": published[t] - recorded[t],
            "reported_lost": report[t].lost if report and t in report else None,
        }
        for t in sorted(published)
    }
    lost = sum(v["lost"] for v in topics.values())
    return {
        "duration_s": round(wall, 2),
        "publisher_late_ticks": late_ticks,
        "published": sum(published.values()),
        "published_per_s": round(sum(published.values()) / wall),
        "recorded": sum(recorded.values()),
        "lost": lost,
        "reported_lost": sum(t.lost for t in report.values()) if report else None,
        "extra": sorted(set(recorded) - set(published)),
        "recorder_own_diagnostics_recorded": own_diagnostics,
        "recorder_cpu_percent": round(100.0 * cpu / wall, 1),
        "recorder_peak_rss_mb": rss,
        "recorder_exit_code": proc.returncode,
        "topics": topics,
    }


def main() -> None:
    """Run the scenarios and print the JSON result."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="seconds per scenario")
    parser.add_argument(
        "--scenario", choices=[*SCENARIOS, "all"], default="all", help="which scenario to run"
    )
    parser.add_argument("--keep", type=Path, default=None, help="write the bags here and keep them")
    args = parser.parse_args()
    names = list(SCENARIOS) if args.scenario == "all" else [args.scenario]
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
        result = {name: run(name, args.duration, args.keep) for name in names}
    else:
        with tempfile.TemporaryDirectory() as tmp:
            result = {name: run(name, args.duration, Path(tmp)) for name in names}
    print(json.dumps(result, indent=1))
    ok = all(r["lost"] == 0 and r["reported_lost"] == 0 and not r["extra"] for r in result.values())
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
