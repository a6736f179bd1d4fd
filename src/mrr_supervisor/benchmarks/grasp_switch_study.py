"""The knob force at the grasp and at the POSITION->TORQUE switch after it; without ROS, JSON.

What the door task does at the knob, on the sim's world and emulated module firmware alone (COMMAND
frames go through the firmware's own receive path, as the drivers send them): every module in
POSITION follows a joint path from the sim's start to the pre-grasp pose (2 s) and on to the grasp
pose (1 s), holds (``--hold``), the world grasps the knob, POSITION holds ``--post-hold`` more,
then every module enters TORQUE with the torque loop at once, commanding gravity only. After the
approach the position loops leave up to the drives' breakaway torque pressed into their friction;
this measures what the grasp and the switch put on the knob.

    ./mrr exec -- python src/mrr_supervisor/benchmarks/grasp_switch_study.py [--waist-start-deg DEG]

Prints ``grasp_peak_n`` (largest knob force while POSITION holds after the grasp),
``switch_peak_n`` (largest in the 0.8 s after the switch), ``settled_n`` (largest from 0.4 s
after it) and ``held_motor_torque_nm`` per module at the grasp.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np
from mrr_protocol.codec import Frame, Mode
from mrr_sim.door import DoorParams
from mrr_sim.pybullet_sim import ArmSim
from mrr_sim.scenario import WAIST_START_DEG, DoorCase, cart_placement, knob_pose_in_base
from mrr_sim.world import CartPose, World, WorldParams
from mrr_supervisor.ik import offset_along_tool, solve_ik
from mrr_supervisor.model import ArmModel

from mrr_protocol import codec

CYCLE_STEPS = 4  # the host's 250 Hz cycle in 1 kHz physics steps


def run(waist_start_deg: float = WAIST_START_DEG, hold: float = 0.5, post_hold: float = 0.3):
    """One approach, grasp and switch; returns the figures (see the module docstring)."""
    door = DoorParams()
    cart = cart_placement(DoorCase(door.knob_radius, door.friction_moment, waist_start_deg))
    phi0 = math.radians(waist_start_deg)
    start = {"waist": phi0, "wrist_yaw": -phi0}  # the sim's start (sim_node arm.waist_start)
    world = World(WorldParams(door=door, cart=CartPose(*cart), joints=start))
    sim = ArmSim(world, None, overrides={"watchdog_timeout": 1e9})
    model = ArmModel(world.assembly.urdf())
    names = model.joint_names
    modules = {m.name: m.firmware for m in sim.modules}
    sequences = dict.fromkeys(modules, 0)

    def send(name: str, mode: Mode, **signals: float) -> None:
        # each module checks its own stream's numbering and that the STATE named is recent
        # (PROTOCOL.md, "What the module refuses"): number per module, name its newest STATE
        sequences[name] = (sequences[name] + 1) % codec.COMMAND_SEQUENCE_MODULO
        fw = modules[name]
        frame = codec.encode(
            Frame.COMMAND,
            fw.node_id,
            mode=int(mode),
            sequence=sequences[name],
            state_reference=fw.state_sequence,
            **signals,
        )
        fw.receive(*frame, world.time)

    def targets(q: np.ndarray) -> dict[str, float]:
        out = {n: float(q[i]) for i, n in enumerate(names) if n in modules}
        if world.wrist is not None:  # the DAUJ motors' angles for the wrist joints
            yaw, pitch = q[names.index("wrist_yaw")], q[names.index("wrist_pitch")]
            out["wrist_m1"], out["wrist_m3"] = world.wrist.modules_from_joints(yaw, pitch)
        return out

    def cycle(command: dict[str, tuple[Mode, dict]]) -> float:
        """One host cycle: the commands, then the physics; the largest knob force in it."""
        for name, (mode, signals) in command.items():
            send(name, mode, **signals)
        peak = 0.0
        for _ in range(CYCLE_STEPS):
            sim.step()
            peak = max(peak, float(np.linalg.norm(world.knob_wrench()[0])))
        return peak

    def position(q: np.ndarray) -> dict[str, tuple[Mode, dict]]:
        g = model.gravity(q)
        return {
            n: (
                Mode.POSITION,
                {
                    "position_setpoint": t,
                    "feedforward_torque": g[names.index(n)] if n in names else 0,
                },
            )
            for n, t in targets(q).items()
        }

    try:
        q0 = np.array([world.joint_positions()[n] for n in names])
        grasp = knob_pose_in_base(cart, door.knob_radius, door.knob_height)
        q_pre = solve_ik(model, offset_along_tool(grasp, -0.05), q0).q
        q_grasp = solve_ik(model, grasp, q_pre).q
        for a, b, duration in ((q0, q_pre, 2.0), (q_pre, q_grasp, 1.0), (q_grasp, q_grasp, hold)):
            n = round(duration / (CYCLE_STEPS * world.params.time_step))
            for k in range(n):
                cycle(position(a + (b - a) * (k + 1) / n))
        world.grasp()
        held = {n: round(f.motor_torque, 2) for n, f in modules.items()}
        grasp_peak = max(
            cycle(position(q_grasp))
            for _ in range(round(post_hold / (CYCLE_STEPS * world.params.time_step)))
        )
        g = model.gravity(q_grasp)
        torque = {
            n: (
                Mode.TORQUE,
                {
                    "torque_setpoint": 0.0,
                    "feedforward_torque": g[names.index(n)] if n in names else 0.0,
                    "torque_loop": 1,
                    "rest_leak": 0,
                },
            )
            for n in modules
        }
        after = [cycle(torque) for _ in range(200)]  # 0.8 s
    finally:
        world.close()
    return {
        "waist_start_deg": waist_start_deg,
        "grasp_peak_n": round(grasp_peak, 1),
        "switch_peak_n": round(max(after), 1),
        "settled_n": round(max(after[100:]), 1),
        "held_motor_torque_nm": held,
    }


def main(argv: list[str] | None = None) -> int:
    """Run once and print the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--waist-start-deg", type=float, default=WAIST_START_DEG)
    parser.add_argument("--hold", type=float, default=0.5, help="POSITION hold before the grasp, s")
    parser.add_argument("--post-hold", type=float, default=0.3, help="and after it, s")
    args = parser.parse_args(argv)
    if args.hold < 0.0 or args.post_hold <= 0.0:
        print("grasp_switch_study: --hold must be >= 0 and --post-hold > 0 s", file=sys.stderr)
        return 2
    print(json.dumps(run(args.waist_start_deg, args.hold, args.post_hold)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
