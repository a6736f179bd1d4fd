"""The sim loop (mrr_sim.pybullet_sim): firmware on CAN drives the PyBullet joints.

A host speaks the module protocol (mrr_protocol's DBC) on an in-process virtual bus, as the
joint drivers do; the wrist motors use the documented identity mapping (wrist_m1 -> wrist_yaw,
wrist_m3 -> wrist_pitch) of :meth:`mrr_sim.world.World.module_joint`.
"""

from __future__ import annotations

import itertools
import math

import can
import pytest
from mrr_protocol.codec import Frame, Mode, arbitration_id, decode, encode
from mrr_sim.pybullet_sim import ArmSim, Pacer
from mrr_sim.world import World, WorldParams

_channels = itertools.count()


@pytest.fixture
def rig():
    channel = f"mrr_sim_test_{next(_channels)}"
    host = can.Bus(interface="virtual", channel=channel)
    sim_bus = can.Bus(interface="virtual", channel=channel)
    world = World()
    sim = ArmSim(world, sim_bus, seed=3)
    yield host, sim
    host.shutdown()
    sim_bus.shutdown()
    world.close()


def _drain_states(host: can.BusABC) -> dict[int, float]:
    positions = {}
    while (message := host.recv(timeout=0.0)) is not None:
        if message.arbitration_id >> 7 == arbitration_id(Frame.STATE, 1) >> 7:
            decoded = decode(message.arbitration_id, bytes(message.data))
            positions[message.arbitration_id & 0x7F] = decoded.signals["position"]
    return positions


def test_modules_and_the_joints_they_move(rig):
    _, sim = rig
    mapping = {m.name: m.joints for m in sim.modules}
    assert mapping == {
        "waist": ("waist",),
        "shoulder": ("shoulder",),
        "elbow": ("elbow",),
        "wrist_m1": ("wrist_yaw", "wrist_pitch"),  # the DAUJ couples both motors
        "wrist_m3": ("wrist_yaw", "wrist_pitch"),
        "gripper_roll": ("gripper_roll",),
    }
    assert [m.firmware.node_id for m in sim.modules] == [1, 2, 3, 4, 5, 6]
    # Firmware rating and limits come from the description.
    shoulder = sim.world.assembly.can_module("shoulder")
    config = sim.by_node[2].firmware.config
    assert config.rated_torque == shoulder.rated_torque
    assert (config.position_min, config.position_max) == (shoulder.lower, shoulder.upper)


def test_position_mode_over_can_holds_the_app_b_pose(rig):
    host, sim = rig
    world = sim.world
    modules = world.module_positions()
    target = {m.firmware.node_id: modules[m.name] for m in sim.modules}
    joints0 = world.joint_positions()
    seconds, period = 3.0, 4  # a 250 Hz host cycle, as the drivers run
    worst = 0.0
    seen: dict[int, float] = {}
    for step in range(round(seconds / world.params.time_step)):
        if step % period == 0:
            for node, setpoint in target.items():
                arbitration, data = encode(
                    Frame.COMMAND,
                    node,
                    mode=int(Mode.POSITION),
                    sequence=(step // period) % 64,
                    # the newest STATE of the module, as a host that keeps up names
                    state_reference=sim.by_node[node].firmware._state_sequence,
                    position_setpoint=setpoint,
                    feedforward_torque=0.0,
                )
                host.send(can.Message(arbitration_id=arbitration, data=data, is_extended_id=False))
        sim.receive()
        sim.step()
        seen.update(_drain_states(host))
        if step * world.params.time_step > 0.5:  # after the brake release and settling
            q = world.joint_positions()
            worst = max(worst, *(abs(q[n] - joints0[n]) for n in q))
    assert worst < 1e-3, f"worst deviation {worst:.2e} rad"
    # The host sees the module states (encoder positions) on the bus.
    assert set(seen) == set(target)
    for node, position in seen.items():
        assert position == pytest.approx(target[node], abs=1e-3)
    assert sim.counters.send_errors == 0


def test_without_commands_the_brakes_hold_and_nothing_moves(rig):
    _, sim = rig
    start = sim.world.joint_positions()
    for step in range(600):
        sim.receive()
        sim.step()
        if step == 99:  # the DAUJ transmission has taken up the wrist's weight (~1e-4 rad)
            settled = sim.world.joint_positions()
    q = sim.world.joint_positions()
    assert max(abs(q[n] - start[n]) for n in q) < 3e-4
    assert max(abs(q[n] - settled[n]) for n in q) < 1e-6
    assert all(m.firmware.mode.name == "OFF" for m in sim.modules)


def test_a_cut_cable_loses_the_module_frames_both_ways_and_its_watchdog_holds(rig):
    """Fault injection (the fault campaign's "module lost"): once the shoulder's cable is cut,
    no frame of it reaches the host and no host COMMAND reaches it, so its own watchdog trips
    and it holds where it is; the other modules go on answering."""
    from mrr_sim.sim_errors import SimConfigError

    host, sim = rig
    target = {m.firmware.node_id: sim.world.module_positions()[m.name] for m in sim.modules}

    def run(steps: int, start: int) -> set[int]:
        answered: set[int] = set()
        for step in range(start, start + steps):
            if step % 4 == 0:
                for node, setpoint in target.items():
                    arbitration, data = encode(
                        Frame.COMMAND, node, mode=int(Mode.POSITION), sequence=(step // 4) % 64,
                        state_reference=sim.by_node[node].firmware._state_sequence,
                        position_setpoint=setpoint, feedforward_torque=0.0,
                    )  # fmt: skip
                    host.send(
                        can.Message(arbitration_id=arbitration, data=data, is_extended_id=False)
                    )
            sim.receive()
            sim.step()
            answered |= set(_drain_states(host))
        return answered

    assert run(500, 0) == set(target)
    assert sim.by_node[2].firmware.mode is Mode.POSITION
    with pytest.raises(SimConfigError, match="no module nose"):
        sim.disconnect(["nose"])
    sim.disconnect(["shoulder"])
    assert run(300, 500) == set(target) - {2}
    assert sim.by_node[2].firmware.mode is Mode.FAULT  # its host watchdog tripped
    assert sim.by_node[2].firmware.fault_code.name == "HOST_WATCHDOG"
    assert all(sim.by_node[n].firmware.mode is Mode.POSITION for n in target if n != 2)
    sim.disconnect([])
    assert 2 in run(100, 800)


def test_pacer_paces_and_free_runs():
    now = [100.0]
    pacer = Pacer(1.0, clock=lambda: now[0])
    assert pacer.wait_time(0.010) == pytest.approx(0.010)
    now[0] += 0.010
    assert pacer.wait_time(0.010) == pytest.approx(0.0)
    half = Pacer(0.5, clock=lambda: now[0])
    assert half.wait_time(0.010) == pytest.approx(0.020)
    assert Pacer(0.0, clock=lambda: now[0]).wait_time(1e6) == 0.0
    late = Pacer(1.0, clock=lambda: now[0])
    now[0] += 5.0  # the machine stalled: resynchronise instead of racing to catch up
    assert late.wait_time(0.001) == 0.0 and late.resyncs == 1
    assert late.wait_time(0.002) == pytest.approx(0.001)
    with pytest.raises(ValueError):
        Pacer(-1.0)
    assert math.isfinite(pacer.wait_time(1.0))


def test_pacer_catches_up_at_most_max_lag():
    now = [0.0]
    tight = Pacer(1.0, clock=lambda: now[0], max_lag=0.05)
    now[0] += 0.04  # 40 ms behind: within max_lag, it goes on and catches up (bounded pace)
    assert tight.wait_time(0.001) == 0.0 and tight.resyncs == 0
    now[0] += 0.02  # 60 ms behind: beyond it, sim time slips instead of bursting ahead
    assert tight.wait_time(0.001) == 0.0 and tight.resyncs == 1
    assert tight.wait_time(0.002) == pytest.approx(0.001)
    loose = Pacer(1.0, clock=lambda: now[0])  # the default tolerates 1 s
    now[0] += 0.06
    assert loose.wait_time(0.001) == 0.0 and loose.resyncs == 0
    with pytest.raises(ValueError):
        Pacer(1.0, max_lag=-0.1)
    with pytest.raises(ValueError):
        Pacer(1.0, catch_up=1.0)


def test_pacer_recovers_a_stall_at_a_bounded_pace():
    """After a 300 ms stall: no resync, never more than 1.25x, and back on the wall clock."""
    now = [0.0]
    pacer = Pacer(1.0, clock=lambda: now[0])
    dt, step_cost = 0.001, 0.0002
    sim, steps = 0.0, []  # (wall, sim) at each step
    stalled = False
    while now[0] < 3.0:
        if not stalled and now[0] >= 0.5:
            now[0] += 0.3  # the process was descheduled
            stalled = True
        wait = pacer.wait_time(sim + dt)
        if wait > 0.0:
            now[0] += wait
            continue
        sim += dt
        steps.append((now[0], sim))
        now[0] += step_cost
    assert pacer.resyncs == 0
    # over any 100 steps (0.1 s of sim time) the sim ran at most 1.25x the wall clock (one
    # step of slack for where the window starts), and at about that while catching up
    windows = list(zip(steps, steps[100:], strict=False))
    assert all(s1 - s0 <= 1.25 * (w1 - w0) + dt for (w0, s0), (w1, s1) in windows)
    assert max((s1 - s0) / (w1 - w0) for (w0, s0), (w1, s1) in windows) > 1.2
    wall_end, sim_end = steps[-1]
    assert sim_end == pytest.approx(wall_end, abs=2 * dt)  # the factor over the run is exact


def test_identity_wrist_mapping():
    """The documented alternative: motor k drives URDF joint k, angle for angle."""
    world = World(WorldParams(wrist="identity"))
    try:
        sim = ArmSim(world, None)
        mapping = {m.name: m.joints for m in sim.modules}
        assert mapping["wrist_m1"] == ("wrist_yaw",)
        assert mapping["wrist_m3"] == ("wrist_pitch",)
        assert world.module_positions()["wrist_m3"] == world.joint_positions()["wrist_pitch"]
    finally:
        world.close()
