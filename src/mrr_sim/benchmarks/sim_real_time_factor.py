"""Benchmark: the PyBullet sim's real-time factor. Prints one JSON object.

Three figures, all with the full thesis arm, the door and every emulated module on a bus:

- ``core_free_running``: the sim loop alone (:class:`mrr_sim.pybullet_sim.ArmSim`, no ROS),
  as fast as possible;
- ``node_free_running``: the ``sim`` node (``real_time_factor`` 0) publishing /clock every step
  and the ground truth at 100 Hz;
- ``node_paced``: the same node paced at ``real_time_factor`` 1.

Run inside the built environment::

    ./mrr exec -- python src/mrr_sim/benchmarks/sim_real_time_factor.py [--seconds 5]
"""

from __future__ import annotations

import argparse
import json
import threading
import time

import can
import rclpy
from mrr_sim.pybullet_sim import ArmSim
from mrr_sim.sim_node import SimNode
from mrr_sim.world import World
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter


def core_free_running(seconds: float) -> dict[str, float]:
    """Sim time per wall time of the bare loop."""
    bus = can.Bus(interface="virtual", channel="mrr_bench_core")
    world = World()
    sim = ArmSim(world, bus)
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        sim.receive()
        sim.step()
    wall = time.perf_counter() - start
    result = {
        "sim_seconds": world.time,
        "wall_seconds": wall,
        "real_time_factor": world.time / wall,
    }
    world.close()
    bus.shutdown()
    return result


def node_run(seconds: float, factor: float, channel: str) -> dict[str, float]:
    """Sim time per wall time of the node, spun by its own executor."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = SimNode(
        context=context,
        parameter_overrides=[
            Parameter("can.interface", value="virtual"),
            Parameter("can.channel", value=channel),
            Parameter("real_time_factor", value=factor),
        ],
    )
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    node.start()
    time.sleep(1.0)  # warm up
    sim0, wall0 = node.world.time, time.perf_counter()
    time.sleep(seconds)
    sim1, wall1 = node.world.time, time.perf_counter()
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return {
        "sim_seconds": sim1 - sim0,
        "wall_seconds": wall1 - wall0,
        "real_time_factor": (sim1 - sim0) / (wall1 - wall0),
        "pacer_resyncs": node.pacer.resyncs,
    }


def main() -> None:
    """Run the three measurements and print JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="wall seconds per figure")
    args = parser.parse_args()
    result = {
        "benchmark": "mrr_sim real-time factor (thesis_arm + door + 6 emulated modules)",
        "physics_step_s": 1e-3,
        "core_free_running": core_free_running(args.seconds),
        "node_free_running": node_run(args.seconds, 0.0, "mrr_bench_free"),
        "node_paced": node_run(args.seconds, 1.0, "mrr_bench_paced"),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
