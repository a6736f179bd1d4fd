"""The knob force of one force-strategy pull, in one process, without ROS; prints JSON.

This isolates what the force law puts on the knob from everything the graph adds (DDS,
scheduling, latency jitter): the PyBullet world and the emulated module firmware of
``mrr_sim`` step at 1 kHz, and every 4 ms (the demo graph's 250 Hz) the supervisor core's law
tau = J_b^T F_b + g - D q_dot (``mrr_supervisor.force_control``, with its pull-speed regulator)
is evaluated on the joint states the modules sense and sent to their TORQUE modes with the
torque-sensor loop on, one cycle late. The wrist's share goes through ``mrr_wrist.wrist_core``
((4-28)) as the wrist node sends it. It pulls from the closed door until the door is at
``--stop-deg`` (the demo graph repositions at 12 deg).

    ./mrr exec -- python src/mrr_supervisor/benchmarks/knob_force_study.py [--wrist identity]
        [--waist-start-deg DEG]

``--wrist identity`` replaces the DAUJ by the sim's simple wrist (motor k drives wrist joint
k one to one), to tell what the DAUJ adds. ``--frictionless MODULE ...`` takes the sim's truth
friction out of those modules' drives, to tell which drive's friction puts the internal force
on the knob (with ``--radius 1.0 --friction 12``: ``wrist_m1 wrist_m3``, the DAUJ motors, whose
drives turn slowly and reverse during the pull; their torque loop's gain while stuck,
``torque_loop_rest_gain`` in ``mrr_sim.module_firmware``, sets how long each reversal takes).
``--waist-start-deg`` places the cart as the demo does (thesis 5.4.2; default the demo's
``WAIST_START_DEG``, -25 deg; 0 is the thesis's App. B).
Steady pulling is as in the demo's evaluation: from 1 s after the door began to move.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys

import mrr_description
import numpy as np
from mrr_protocol.codec import Mode
from mrr_sim.door import DoorParams
from mrr_sim.joint_plant import JointPlant, NoFriction
from mrr_sim.pybullet_sim import ArmSim
from mrr_sim.scenario import WAIST_START_DEG, DoorCase, cart_placement
from mrr_sim.world import CartPose, World, WorldParams
from mrr_supervisor.force_control import (
    ForceController,
    PullForceRegulator,
    default_damping,
    door_pull_wrench,
    pull_speed,
)
from mrr_supervisor.model import ArmModel

from mrr_wrist import wrist_core

WRIST_JOINTS = ("wrist_yaw", "wrist_pitch")
WRIST_MOTORS = ("wrist_m1", "wrist_m3")


def _wrist_state(sensed: dict[str, tuple[float, float]], dauj: bool):
    """(positions, velocities) of (wrist_yaw, wrist_pitch) and the two motor samples."""
    m1, m3 = (
        wrist_core.MotorSample(*sensed[m], 0.0, 0.0, 0.0, wrist_core.Mode.TORQUE)
        for m in WRIST_MOTORS
    )
    if not dauj:  # identity: motor k is joint k
        return (
            tuple(sensed[m][0] for m in WRIST_MOTORS),
            tuple(sensed[m][1] for m in WRIST_MOTORS),
            (m1, m3),
        )
    state = wrist_core.joint_state(m1, m3)
    return state.position, state.velocity, (m1, m3)


def run(
    wrist: str,
    *,
    pull: float,
    speed: float,
    rate: float,
    stop_deg: float,
    seconds: float,
    waist_start_deg: float = WAIST_START_DEG,
    radius: float | None = None,
    friction_moment: float | None = None,
    frictionless: tuple[str, ...] = (),
    assembly: str = "thesis_arm",
) -> dict[str, object]:
    """One pull; returns the figures of its steady part (default door: thesis 5.3.2)."""
    door = DoorParams()
    if radius is not None:  # the panel as the demo builds it for this radius
        door = dataclasses.replace(door, knob_radius=radius, width=max(door.width, radius + 0.1))
    if friction_moment is not None:
        door = dataclasses.replace(door, friction_moment=friction_moment)
    case = DoorCase(door.knob_radius, door.friction_moment, waist_start_deg)
    cart = CartPose(*cart_placement(case, assembly))
    phi0 = math.radians(waist_start_deg)
    # the sim's start for this placement (sim_node's arm.waist_start)
    start = {"waist": phi0, "wrist_yaw": -phi0} if waist_start_deg else None
    world = World(WorldParams(assembly=assembly, door=door, wrist=wrist, cart=cart, joints=start))
    plants = world.module_plants()
    unknown = sorted(set(frictionless) - set(plants))
    if unknown:
        world.close()
        raise ValueError(f"no module {', '.join(unknown)}; the arm has {', '.join(plants)}")
    for name in frictionless:
        plant = plants[name]
        if isinstance(plant, JointPlant):
            plant.friction = NoFriction()
        else:
            plant.friction = None
    sim = ArmSim(world, None, overrides={"watchdog_timeout": 1e9})
    model = ArmModel(world.assembly.urdf())
    names = model.joint_names
    modules = {m.name: m.firmware for m in sim.modules}
    # a DAUJ wrist (two motors for wrist_yaw / wrist_pitch), or the joints' own modules
    coupled = set(WRIST_MOTORS) <= set(modules)
    dauj = coupled and wrist == "dauj"
    for firmware in modules.values():
        # driven directly, as COMMAND frames with mode TORQUE and torque_loop 1 would
        firmware._enter(Mode.TORQUE)
        firmware.torque_loop = True
    world.grasp()
    q0 = np.array([world.joint_positions()[n] for n in names])
    controller = ForceController(model, default_damping(model, q0))
    regulator = PullForceRegulator(speed=speed, max_force=pull)
    steps_per_cycle = round(1000.0 / rate)
    dt = steps_per_cycle * 1e-3
    pending: dict[str, tuple[float, float]] | None = None
    rows = []
    for step in range(round(seconds * 1000)):
        if step % steps_per_cycle == 0:
            if pending is not None:  # last cycle's command arrives now
                for name, (setpoint, feedforward) in pending.items():
                    modules[name].torque_setpoint = setpoint
                    modules[name].feedforward = feedforward
            sensed = {n: (f.position, f.velocity) for n, f in modules.items()}
            joint = {n: sensed[n] for n in names if n in sensed}
            if coupled:
                wq, wv, (m1, m3) = _wrist_state(sensed, dauj)
                joint.update({j: (p, v) for j, p, v in zip(WRIST_JOINTS, wq, wv, strict=True)})
            q = np.array([joint[n][0] for n in names])
            qdot = np.array([joint[n][1] for n in names])
            sample = model.evaluate(q)
            force = regulator.update(pull_speed(sample, qdot), dt)
            terms = controller.compute(q, qdot, door_pull_wrench(force), sample)
            task, gravity = terms.tau - terms.gravity, terms.gravity
            pending = {
                n: (float(task[i]), float(gravity[i])) for i, n in enumerate(names) if n in modules
            }
            iy, ip = (names.index(j) for j in WRIST_JOINTS)
            if dauj:
                command = wrist_core.JointCommand(
                    (float(task[iy]), float(task[ip])), (float(gravity[iy]), float(gravity[ip]))
                )
                plan = wrist_core.motor_commands(wrist_core.Mode.TORQUE, command, m1, m3)
                for motor, mc in zip(WRIST_MOTORS, plan.motors, strict=True):
                    pending[motor] = (mc.setpoint, mc.feedforward_torque)
            elif coupled:
                for motor, i in zip(WRIST_MOTORS, (iy, ip), strict=True):
                    pending[motor] = (float(task[i]), float(gravity[i]))
        sim.step()
        if step % 10 == 0:
            f, _ = world.knob_wrench()
            angle = world.door.angle
            rows.append((world.time, angle, world.door.velocity, *f, force))
            if math.degrees(angle) >= stop_deg:
                break
    world.close()
    a = np.array(rows)
    moving = a[np.abs(a[:, 2]) > math.radians(1.0), 0]
    steady = a[a[:, 0] >= moving[0] + 1.0] if len(moving) else a[:0]
    if not len(steady):
        return {"wrist": wrist, "error": "the door did not move into steady pulling"}
    along = -steady[:, 4]
    internal = np.hypot(steady[:, 3], steady[:, 5])
    commanded = float(steady[:, 6].mean())
    return {
        "assembly": assembly,
        "wrist": wrist if coupled else "its own modules",
        "frictionless": list(frictionless),
        "waist_start_deg": waist_start_deg,
        "door_radius_m": door.knob_radius,
        "pivot_friction_nm": door.friction_moment,
        "rate_hz": rate,
        "pull_speed_m_s": speed,
        "door_deg": round(math.degrees(a[-1, 1]), 2),
        "steady_s": round(float(steady[-1, 0] - steady[0, 0]), 2),
        "mean_commanded_force_n": round(commanded, 2),
        "mean_knob_force_along_pull_n": round(float(along.mean()), 2),
        "along_pull_error_pct": round(100.0 * (along.mean() - commanded) / commanded, 1),
        "peak_internal_force_n": round(float(internal.max()), 2),
        "internal_force_p95_n": round(float(np.percentile(internal, 95)), 2),
        "internal_force_pct": round(100.0 * float(internal.max()) / commanded, 1),
    }


def main(argv: list[str] | None = None) -> int:
    """Parse the options, run the pull, print its JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--wrist", choices=("dauj", "identity"), default="dauj")
    parser.add_argument("--pull", type=float, default=30.0, help="largest pull, N")
    parser.add_argument("--speed", type=float, default=0.05, help="pull speed, m/s (the demo's)")
    parser.add_argument("--rate", type=float, default=250.0, help="host cycle, Hz")
    parser.add_argument("--stop-deg", type=float, default=12.0, help="door angle to stop at")
    parser.add_argument("--seconds", type=float, default=15.0, help="longest pull, s")
    parser.add_argument(
        "--waist-start-deg", type=float, default=WAIST_START_DEG, help="cart placement, deg"
    )
    parser.add_argument("--radius", type=float, default=None, help="knob radius r, m")
    parser.add_argument("--friction", type=float, default=None, help="pivot friction M_f, N*m")
    parser.add_argument(
        "--assembly",
        default="thesis_arm",
        help="arm description (thesis_arm_spherical: the thesis's rigid spherical wrist)",
    )
    parser.add_argument(
        "--frictionless",
        nargs="+",
        default=[],
        metavar="MODULE",
        help="modules whose drives get no truth friction (e.g. wrist_m1 wrist_m3)",
    )
    args = parser.parse_args(argv)
    try:
        figures = run(
            args.wrist,
            pull=args.pull,
            speed=args.speed,
            rate=args.rate,
            stop_deg=args.stop_deg,
            seconds=args.seconds,
            waist_start_deg=args.waist_start_deg,
            radius=args.radius,
            friction_moment=args.friction,
            frictionless=tuple(args.frictionless),
            assembly=args.assembly,
        )
    except (ValueError, mrr_description.DescriptionError) as exc:
        print(f"knob_force_study: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
