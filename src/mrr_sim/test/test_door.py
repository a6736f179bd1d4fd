"""Door physics (mrr_sim.door): pivot friction M_f, eqs. (5.1) and (5.2)."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest
from mrr_sim.door import Door, DoorParams
from mrr_sim.sim_errors import SimConfigError

DT = 1e-3  # the sim's fixed 1 kHz step
DEG_IN_RAD = math.pi / 180.0


@pytest.fixture
def client():
    cid = pb.connect(pb.DIRECT)
    pb.setGravity(0, 0, -9.81, physicsClientId=cid)
    pb.setTimeStep(DT, physicsClientId=cid)
    yield cid
    pb.disconnect(cid)


def _pull_torque(door: Door, client: int, torque: float, seconds: float) -> None:
    """Pull at the knob, along the door normal, with a constant moment F r about the hinge."""
    force = torque / door.params.knob_radius
    for _ in range(round(seconds / DT)):
        door.pull(force)
        pb.stepSimulation(physicsClientId=client)


@pytest.mark.parametrize("friction_moment", [12.0, 18.0, 24.0])
def test_pull_below_friction_moment_does_not_open(client, friction_moment):
    door = Door(client, DoorParams(friction_moment=friction_moment))
    _pull_torque(door, client, 0.9 * friction_moment, seconds=1.0)
    assert abs(door.angle) < 1e-4
    assert abs(door.velocity) < 1e-3


@pytest.mark.parametrize("friction_moment", [12.0, 18.0, 24.0])
def test_pull_above_friction_moment_opens_as_eq_5_1(client, friction_moment):
    params = DoorParams(friction_moment=friction_moment, viscous=0.0)
    door = Door(client, params)
    torque, seconds = 1.2 * friction_moment, 0.5
    _pull_torque(door, client, torque, seconds)
    # (5.1): J_d rho_dd = F r - M_f, from rest: rho = (F r - M_f) t^2 / (2 J_d).
    expected = (torque - friction_moment) * seconds**2 / (2.0 * params.inertia)
    assert door.angle > 0.01
    assert door.angle == pytest.approx(expected, rel=0.10)


def test_door_does_not_open_by_pushing(client):
    door = Door(client)
    _pull_torque(door, client, -40.0, seconds=0.5)
    assert door.angle == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize(("friction_moment", "radius"), [(18.0, 0.8), (12.0, 0.6), (24.0, 0.8)])
def test_slow_ramp_breaks_away_at_friction_moment_over_radius(client, friction_moment, radius):
    door = Door(client, DoorParams(friction_moment=friction_moment, knob_radius=radius))
    rate = 4.0  # N/s, a slow ramp of the pull force
    force = 0.0
    for _ in range(round(60.0 / DT)):
        door.pull(force)
        pb.stepSimulation(physicsClientId=client)
        if door.angle > 1e-3:
            break
        force += rate * DT
    assert door.angle > 1e-3, "the door never opened"
    # (5.2): F = M_f / r when the door starts to open slowly.
    assert force * radius == pytest.approx(friction_moment, rel=0.10)


@pytest.mark.parametrize("friction_moment", [12.0, 18.0, 24.0])
def test_slow_constant_speed_pull_needs_friction_moment(client, friction_moment):
    door = Door(client, DoorParams(friction_moment=friction_moment))
    r = door.params.knob_radius
    target = 0.03  # rad/s: a slow opening
    kp, ki = 300.0, 2000.0  # PI on the door speed, N per rad/s and N per rad
    integral, moments = 0.0, []
    for i in range(round(4.0 / DT)):
        error = target - door.velocity
        integral += error * DT
        force = max(0.0, kp * error + ki * integral)
        door.pull(force)
        pb.stepSimulation(physicsClientId=client)
        if i * DT > 2.0:
            moments.append(force * r)
    assert door.velocity == pytest.approx(target, rel=0.2)
    # (5.2): F r -> M_f (+ the small viscous part b * rho_dot).
    assert float(np.mean(moments)) == pytest.approx(friction_moment, rel=0.10)


@pytest.mark.parametrize(("hinge_side", "side"), [("left", 1), ("right", -1)])
def test_knob_position_follows_the_door(client, hinge_side, side):
    """The mirrored door ("right") is the thesis's reflected in y = 0: its knob starts at
    (0, -r) and an opening angle turns it towards +x, as the thesis door's does."""
    door = Door(client, DoorParams(hinge_side=hinge_side))
    for angle in (0.0, 0.2, 0.7):
        door.reset(angle)
        position, quat = door.panel_pose()
        R = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
        knob = position + R @ door.knob_local()
        assert np.allclose(knob, door.knob_position(), atol=1e-9)
        r = door.params.knob_radius
        expected = [r * math.sin(angle), side * r * math.cos(angle)]
        assert np.allclose(knob[:2], expected, atol=1e-9)
        assert np.allclose(R @ [1.0, 0.0, 0.0], door.outward_normal(), atol=1e-9)


def test_the_hinge_side_is_checked(client):
    with pytest.raises(SimConfigError, match="hinge_side='up' is out of range 'left' or 'right'"):
        Door(client, DoorParams(hinge_side="up"))


def test_friction_moment_range_is_checked(client):
    with pytest.raises(SimConfigError, match="friction_moment"):
        Door(client, DoorParams(friction_moment=31.0))
    door = Door(client)
    with pytest.raises(SimConfigError, match=r"0\.\.30"):
        door.set_friction_moment(-1.0)


def test_panel_geometry(client):
    params = DoorParams()
    door = Door(client, params)
    lower, upper = pb.getAABB(door.body, Door.HINGE, physicsClientId=client)
    # Closed: the panel fills x in [-t, 0], y in [0, w] (hinge at y = 0), z in [0, h].
    assert np.allclose(lower, [-params.thickness, 0.0, 0.0], atol=1e-3)
    assert np.allclose(upper, [0.0, params.width, params.height], atol=1e-3)
    mirrored = Door(client, DoorParams(hinge_side="right"))
    lower, upper = pb.getAABB(mirrored.body, Door.HINGE, physicsClientId=client)
    assert np.allclose(lower, [-params.thickness, -params.width, 0.0], atol=1e-3)
    assert np.allclose(upper, [0.0, 0.0, params.height], atol=1e-3)


def _step(door: Door, client: int, force: float = 0.0) -> None:
    door.pull(force)
    door.before_step()
    pb.stepSimulation(physicsClientId=client)


@pytest.mark.parametrize(("stiffness", "preload"), [(10.0, 4.0), (25.0, 0.0), (0.0, 10.0)])
def test_a_closer_adds_its_moment_to_what_a_slow_pull_needs(client, stiffness, preload):
    """Issue 25's closer, M_c = P + k rho: at 15 deg the door holds under a pull moment just
    below M_f + M_c and opens under one just above it."""
    angle = 15.0 * DEG_IN_RAD
    need = 12.0 + preload + stiffness * angle
    for factor, opens in ((0.93, False), (1.08, True)):
        door = Door(client, DoorParams(friction_moment=12.0, closer_stiffness=stiffness,
                                       closer_preload=preload))  # fmt: skip
        door.reset(angle)
        force = factor * need / door.params.knob_radius
        for _ in range(round(0.5 / DT)):
            _step(door, client, force)
        moved = door.angle - angle
        assert (moved > 1e-3) is opens, (factor, moved)
        if not opens:
            assert abs(moved) < 1e-3  # nor does the closer win against friction and pull
        pb.removeBody(door.body, physicsClientId=client)


def test_a_released_door_with_a_closer_above_its_friction_swings_shut(client):
    door = Door(client, DoorParams(friction_moment=6.0, closer_stiffness=20.0, closer_preload=5.0))
    door.reset(30.0 * DEG_IN_RAD)
    for _ in range(round(3.0 / DT)):
        _step(door, client)
    assert door.angle < 1.0 * DEG_IN_RAD
    pb.removeBody(door.body, physicsClientId=client)
    # without a closer the same door stays where it was left
    plain = Door(client, DoorParams(friction_moment=6.0))
    plain.reset(30.0 * DEG_IN_RAD)
    for _ in range(round(1.0 / DT)):
        _step(plain, client)
    assert plain.angle == pytest.approx(30.0 * DEG_IN_RAD, abs=1e-4)


def test_closer_ranges_are_checked():
    with pytest.raises(SimConfigError, match="closer_stiffness"):
        DoorParams(closer_stiffness=30.0).validate()
    with pytest.raises(SimConfigError, match="closer_preload"):
        DoorParams(closer_preload=-1.0).validate()
    assert DoorParams(closer_stiffness=10.0, closer_preload=2.0).closer_moment(-0.1) == 2.0


def _extended_5_1(params: DoorParams, force: float, seconds: float) -> list[float]:
    """The door angle every DT of (5.1) with the closer and hinge damping (issue 25):
    J theta_dd = F r - M_f sgn(theta_d) - k (theta + theta_0) - c theta_d, theta_0 = P / k,
    from rest at 0, integrated at DT / 20 (semi-implicit Euler); the door opens only while the
    pull's moment beats friction and closer (stiction at rest)."""
    j, r = params.inertia, params.knob_radius
    theta = velocity = 0.0
    out = []
    sub = DT / 20.0
    for _ in range(round(seconds / DT)):
        for _ in range(20):
            drive = force * r - params.closer_moment(theta) - params.viscous * velocity
            if velocity == 0.0 and abs(drive) <= params.friction_moment:
                continue  # stuck
            friction = math.copysign(params.friction_moment, velocity if velocity else drive)
            velocity += (drive - friction) / j * sub
            theta += velocity * sub
        out.append(theta)
    return out


@pytest.mark.parametrize(
    "params",
    [
        DoorParams(friction_moment=6.0, closer_stiffness=20.0, closer_preload=5.0, viscous=10.0),
        DoorParams(friction_moment=12.0, closer_stiffness=25.0, closer_preload=0.0, viscous=20.0),
        DoorParams(friction_moment=18.0, closer_stiffness=0.0, closer_preload=10.0, viscous=0.0),
        DoorParams(
            friction_moment=12.0,
            closer_stiffness=25.0,
            closer_preload=5.0,
            viscous=20.0,
            hinge_side="right",
        ),
    ],
    ids=["light", "stiff_closer", "preload_only", "mirrored"],
)
def test_a_pulled_door_follows_5_1_extended_with_its_closer_and_damping(client, params):
    """The sim's door against the ODE of issue 25 on its own: a constant pull opens it as
    J theta_dd = F r - M_f sgn(theta_d) - k (theta + theta_0) - c theta_d says, within 3 % of
    the angle the ODE reaches at each of 0.25, 0.5 and 1 s. The mirrored door obeys the same
    ODE: its closer closes it, not the other way."""
    friction, preload = params.friction_moment, params.closer_preload
    stiffness = params.closer_stiffness
    door = Door(client, params)
    # beats friction and the closer up to about 35 deg, so the door keeps moving for the second
    # and stays short of its stop
    force = (friction + preload + 4.0 + stiffness * 0.6) / params.knob_radius
    expected = _extended_5_1(params, force, 1.0)
    angles = []
    for _ in range(round(1.0 / DT)):
        _step(door, client, force)
        angles.append(door.angle)
    for seconds in (0.25, 0.5, 1.0):
        k = round(seconds / DT) - 1
        assert expected[k] > 1.0 * DEG_IN_RAD  # it opened, and noticeably
        assert angles[k] == pytest.approx(expected[k], rel=0.03), seconds
