"""The knob force at the grasp and at the switch to the pull's TORQUE; without ROS, JSON.

What the door task does at the knob, on the sim's world and emulated module firmware alone (COMMAND
frames go through the firmware's own receive path, as the drivers send them): every module in
POSITION follows a joint path from the sim's start to the pre-grasp pose (2 s) and on to the grasp
pose (1 s) and holds (``--hold``); the world grasps the knob and the arm holds ``--post-hold``
more; then every module enters TORQUE with the torque loop at once, commanding gravity only.

Issue 23 asks for each mechanism's share, so it runs four cases, the grasp model against the
arm's state at the grasp:

- ``rigid``: the old grasp, a fixed constraint at 5000 N from the first step
  (``grip_stiffness`` and ``grasp_closing_time`` 0); ``soft``: the sim's gripper, compliant
  fingers whose grip ramps up to ``grip_force`` over ``grasp_closing_time``
  (:mod:`mrr_sim.gripper`);
- ``stiff``: the arm in POSITION at the grasp, its drives stuck in friction with up to their
  breakaway torque pressed in by the position loops (the door task today); ``compliant``: the
  arm entered TORQUE with the torque loop ``--compliant-lead`` s before the grasp, commanding
  gravity plus a joint impedance about the grasp pose (``--stiffness``, ``--damping``), so the
  closing closes no loop against a stiff arm.

    ./mrr exec -- python src/mrr_experiments/benchmarks/grasp_switch_study.py \
        [--waist-start-deg DEG]

Prints, per case (``rigid_stiff``, ``soft_stiff``, ``rigid_compliant``, ``soft_compliant``),
``grasp_peak_n`` (largest knob force from the grasp to the end of ``--post-hold``),
``switch_peak_n`` (largest in the 0.8 s after the switch to the pull's TORQUE), ``settled_n``
(largest from 0.4 s after it); ``pull_peak_n`` (largest in the pull that follows, the force law
with the pull rising by ``PULL_RATE`` through the door's breakaway) and ``pull_door_deg`` (how far
the door opened in it); and ``held_motor_torque_nm`` per module at the grasp.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
from mrr_protocol.codec import Frame, Mode
from mrr_sim.door import DoorParams
from mrr_sim.pybullet_sim import ArmSim
from mrr_sim.scenario import WAIST_START_DEG, DoorCase, cart_placement, knob_pose_in_base
from mrr_sim.world import CartPose, World, WorldParams
from mrr_supervisor.force_control import ForceController, default_damping, door_pull_wrench
from mrr_supervisor.ik import offset_along_tool, solve_ik
from mrr_supervisor.model import ArmModel

from mrr_protocol import codec
from mrr_wrist import dauj

CYCLE_STEPS = 4  # the host's 250 Hz cycle in 1 kHz physics steps


#: The grasp models as WorldParams overrides: the old rigid grasp (a fixed constraint at
#: 5000 N from the first step) and the sim's compliant fingers (its defaults).
GRASPS: dict[str, dict[str, Any]] = {
    "rigid": {"grip_force": 5000.0, "grasp_closing_time": 0.0, "grip_stiffness": 0.0},
    "soft": {},
}
#: The pull after the switch: the door task's force law with the pull rising from PULL_START
#: by PULL_RATE up to PULL_MAX (the force strategy's speed loop starts about there and rises
#: about so while the door is stuck), for PULL_TIME s: through the default door's breakaway.
PULL_START = 8.0  # N
PULL_RATE = 15.0  # N/s
PULL_MAX = 30.0  # N
PULL_TIME = 1.8  # s
#: The arm at the grasp.
APPROACHES = ("stiff", "compliant")


@dataclass(frozen=True)
class Compliance:
    """The compliant approach: TORQUE with gravity and a joint impedance about the grasp pose.

    Attributes:
        lead: how long before the grasp the arm enters it, s.
        stiffness: N·m/rad per joint (module angle for the DAUJ motors).
        damping: N·m·s/rad.
    """

    lead: float = 0.2
    stiffness: float = 150.0  # the door task's task.grasp_stiffness
    damping: float = 10.0  # and task.grasp_damping


def run(  # noqa: PLR0917 - one scene and its two knobs
    waist_start_deg: float = WAIST_START_DEG,
    hold: float = 0.5,
    post_hold: float = 0.5,
    grasp: str = "rigid",
    approach: str = "stiff",
    compliance: Compliance | None = None,
):
    """One approach, grasp and switch; returns the figures (see the module docstring)."""
    compliance = compliance or Compliance()
    door = DoorParams()
    cart = cart_placement(DoorCase(door.knob_radius, door.friction_moment, waist_start_deg))
    phi0 = math.radians(waist_start_deg)
    start = {"waist": phi0, "wrist_yaw": -phi0}  # the sim's start (sim_node arm.waist_start)
    world = World(WorldParams(door=door, cart=CartPose(*cart), joints=start, **GRASPS[grasp]))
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

    def pull_command(tau: np.ndarray) -> dict[str, tuple[Mode, dict]]:
        """TORQUE with the torque loop; the DAUJ wrist's joint torques mapped by (4-28)."""
        loads = {n: float(tau[i]) for i, n in enumerate(names) if n in modules}
        if world.wrist is not None:
            theta1, theta3 = dauj.module_to_motor_angles(
                modules["wrist_m1"].position, modules["wrist_m3"].position
            )
            pitch, yaw = dauj.arm_joints_to_dauj(
                float(tau[names.index("wrist_yaw")]), float(tau[names.index("wrist_pitch")])
            )
            loads["wrist_m1"], loads["wrist_m3"] = dauj.motor_torques(
                theta1, theta3, pitch, yaw, world.wrist.phi
            )
        return {
            n: (
                Mode.TORQUE,
                {"torque_setpoint": 0.0, "feedforward_torque": t, "torque_loop": 1, "rest_leak": 0},
            )
            for n, t in loads.items()
        }

    try:
        q0 = np.array([world.joint_positions()[n] for n in names])
        knob = knob_pose_in_base(cart, door.knob_radius, door.knob_height)
        q_pre = solve_ik(model, offset_along_tool(knob, -0.05), q0).q
        q_grasp = solve_ik(model, knob, q_pre).q
        period = CYCLE_STEPS * world.params.time_step
        for a, b, duration in ((q0, q_pre, 2.0), (q_pre, q_grasp, 1.0), (q_grasp, q_grasp, hold)):
            n = round(duration / period)
            for k in range(n):
                cycle(position(a + (b - a) * (k + 1) / n))
        held_targets = targets(q_grasp)
        g_grasp = model.gravity(q_grasp)

        def compliant() -> dict[str, tuple[Mode, dict]]:
            return {
                n: (
                    Mode.TORQUE,
                    {
                        "torque_setpoint": compliance.stiffness * (t - modules[n].position)
                        - compliance.damping * modules[n].velocity,
                        "feedforward_torque": g_grasp[names.index(n)] if n in names else 0.0,
                        "torque_loop": 1,
                        "rest_leak": 0,
                    },
                )
                for n, t in held_targets.items()
            }

        hold_command = position if approach == "stiff" else (lambda _q: compliant())
        if approach == "compliant":
            for _ in range(round(compliance.lead / period)):
                cycle(compliant())
        world.grasp()
        held = {n: round(f.motor_torque, 2) for n, f in modules.items()}
        grasp_peak = max(cycle(hold_command(q_grasp)) for _ in range(round(post_hold / period)))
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
        # the pull: tau = J_b^T F_b + g - D qdot (5.4), (5.5), the wrist's share through (4-28)
        law = ForceController(model, default_damping(model, q_grasp))
        pull = []
        for k in range(round(PULL_TIME / period)):
            q = np.array([world.joint_positions()[n] for n in names])
            qdot = np.array([world.joint_velocities()[n] for n in names])
            force = min(PULL_MAX, PULL_START + PULL_RATE * k * period)
            pull.append(cycle(pull_command(law.compute(q, qdot, door_pull_wrench(force)).tau)))
        door_moved = math.degrees(world.door.angle)
    finally:
        world.close()
    return {
        "grasp_peak_n": round(grasp_peak, 1),
        "switch_peak_n": round(max(after), 1),
        "settled_n": round(max(after[100:]), 1),
        "pull_peak_n": round(max(pull), 1),
        "pull_door_deg": round(door_moved, 2),
        "held_motor_torque_nm": held,
    }


def study(
    waist_start_deg: float = WAIST_START_DEG,
    hold: float = 0.5,
    post_hold: float = 0.5,
    compliance: Compliance | None = None,
) -> dict:
    """Every grasp model against every approach (the module docstring)."""
    out: dict = {"waist_start_deg": waist_start_deg}
    for approach in APPROACHES:
        for grasp in GRASPS:
            out[f"{grasp}_{approach}"] = run(
                waist_start_deg, hold, post_hold, grasp, approach, compliance
            )
    return out


def main(argv: list[str] | None = None) -> int:
    """Run once and print the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--waist-start-deg", type=float, default=WAIST_START_DEG)
    parser.add_argument("--hold", type=float, default=0.5, help="POSITION hold before the grasp, s")
    parser.add_argument("--post-hold", type=float, default=0.5, help="and after it, s")
    parser.add_argument(
        "--compliant-lead", type=float, default=Compliance.lead,
        help="compliant: TORQUE entered this long before the grasp, s",
    )  # fmt: skip
    parser.add_argument(
        "--stiffness", type=float, default=Compliance.stiffness,
        help="compliant: joint stiffness about the grasp pose, N·m/rad",
    )  # fmt: skip
    parser.add_argument(
        "--damping", type=float, default=Compliance.damping,
        help="compliant: joint damping, N·m·s/rad",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.hold < 0.0 or args.post_hold <= 0.0 or args.compliant_lead < 0.0:
        print(
            "grasp_switch_study: --hold and --compliant-lead must be >= 0 and --post-hold > 0 s",
            file=sys.stderr,
        )
        return 2
    if args.stiffness < 0.0 or args.damping < 0.0:
        print("grasp_switch_study: --stiffness and --damping must be >= 0", file=sys.stderr)
        return 2
    compliance = Compliance(args.compliant_lead, args.stiffness, args.damping)
    print(json.dumps(study(args.waist_start_deg, args.hold, args.post_hold, compliance)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
