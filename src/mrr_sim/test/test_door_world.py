"""The PyBullet world (mrr_sim.world): App. B placement, torque-controlled joints, grasp, cart."""

from __future__ import annotations

import math
import zlib

import mrr_description
import numpy as np
import pinocchio as pin
import pybullet as pb
import pytest
from mrr_sim.door import DoorParams
from mrr_sim.sim_errors import GraspError, SimConfigError
from mrr_sim.world import (
    CartPose,
    World,
    WorldParams,
    app_b_placement,
    app_b_placement_near,
    png_bytes,
)

L0, L1, L2, C = 0.620, 0.380, 0.380, 0.200  # thesis 5.3.2
KNOB_R, KNOB_H = 0.800, 1.010


@pytest.fixture
def world():
    w = World()
    yield w
    w.close()


@pytest.fixture
def frictionless():
    # Torques straight onto every URDF joint: the identity wrist mapping, no drive friction.
    w = World(WorldParams(joint_friction=False, wrist="identity"))
    yield w
    w.close()


_MODELS: dict[str, pin.Model] = {}


def _model(world: World) -> tuple[pin.Model, np.ndarray]:
    """Pinocchio on the world's URDF (independent of PyBullet), and the world's q in it."""
    name = world.params.assembly
    if name not in _MODELS:
        _MODELS[name] = pin.buildModelFromXML(mrr_description.load(name))
    model = _MODELS[name]
    return model, np.array([world.joint_positions()[n] for n in list(model.names)[1:]])


def _gravity_torques(world: World) -> dict[str, float]:
    """g(q) from Pinocchio on the same URDF, computed independently of PyBullet."""
    model, q = _model(world)
    g = pin.computeGeneralizedGravity(model, model.createData(), q)
    return dict(zip(list(model.names)[1:], g, strict=True))


def test_physics_runs_at_1khz(world):
    assert world.params.time_step == pytest.approx(1e-3)
    params = pb.getPhysicsEngineParameters(physicsClientId=world.client)
    assert params["fixedTimeStep"] == pytest.approx(1e-3)
    world.step(250)
    assert world.time == pytest.approx(0.25)


def test_app_b_placement_puts_the_tool_on_the_knob(world):
    q = world.joint_positions()
    # elbowink2.m at door angle 0, by the law of cosines: the wrist centre H is c in front of
    # the knob at knob height, the cart axis LL + c in front of it.
    ll = L1 * math.cos(math.radians(63)) + L2 * math.cos(math.radians(63 - 45))
    dh = KNOB_H - L0
    d2 = ll**2 + dh**2
    elbow_inner = math.acos((L1**2 + L2**2 - d2) / (2 * L1 * L2))
    t2 = -(math.pi - elbow_inner)  # elbow-up branch, T2 < 0
    t1 = math.atan2(dh, ll) + math.asin(L2 * math.sin(elbow_inner) / math.sqrt(d2))
    assert q["shoulder"] == pytest.approx(-t1, abs=1e-9)
    assert q["elbow"] == pytest.approx(-t2, abs=1e-9)
    assert q["wrist_pitch"] == pytest.approx(t1 + t2, abs=1e-9)
    assert q["waist"] == q["wrist_yaw"] == q["gripper_roll"] == 0.0
    assert world.cart_pose().x == pytest.approx(C + ll)
    assert world.cart_pose().y == pytest.approx(KNOB_R)
    position, R = world.tool_pose()
    assert np.allclose(position, [0.0, KNOB_R, KNOB_H], atol=1e-6)
    # The gripper axis (tool +y) is horizontal and points at the door, normal to it (-x).
    assert np.allclose(R[:, 1], [-1.0, 0.0, 0.0], atol=1e-6)
    assert world.knob_distance() < 1e-6


def test_joints_are_torque_controlled_without_default_motors(frictionless):
    w = frictionless
    start = w.joint_positions()
    w.set_motor_torques({n: 0.0 for n in w.joint_names})
    w.step(300)
    # No motor, no friction, no brake: the arm falls under gravity.
    assert abs(w.joint_positions()["shoulder"] - start["shoulder"]) > 0.05


def test_gravity_torques_from_the_urdf_hold_the_arm(frictionless):
    w = frictionless
    start = w.joint_positions()
    for _ in range(1000):
        w.set_motor_torques(_gravity_torques(w))
        w.step()
    drift = max(abs(w.joint_positions()[n] - start[n]) for n in w.joint_names)
    assert drift < 2e-3


def test_the_rotor_inertia_takes_effect_about_the_joint_axis():
    """PyBullet ignores an unphysical link inertia without a word; J_m on the axis of the
    0.2 kg hand alone was one, and the gripper roll then took 4000 rad/s^2 from 1 N*m (and
    stick-slipped into over-torque faults). With the rotor the roll's inertia is J_m + the
    hand's, about 0.05 kg*m^2."""
    w = World(WorldParams(joint_friction=False, wrist="identity"))
    roll = w.plants["gripper_roll"]
    info = pb.getDynamicsInfo(w.arm, roll.index, physicsClientId=w.client)
    moments = sorted(info[2])
    assert moments[2] <= moments[0] + moments[1] + 1e-12  # a physical tensor
    velocities = []
    for _ in range(11):
        for name, plant in w.plants.items():
            plant.apply(1.0 if name == "gripper_roll" else 0.0, name != "gripper_roll")
        w.step()
        velocities.append(roll.velocity)
    acceleration = (velocities[-1] - velocities[0]) / (10 * w.params.time_step)
    # the hand's own inertia about the roll axis, from the URDF by Pinocchio's CRBA
    model, q = _model(w)
    hand = pin.crba(model, model.createData(), q)[-1, -1]
    assert list(model.names)[-1] == "gripper_roll"
    assert acceleration == pytest.approx(1.0 / (roll.rotor_inertia + hand), rel=0.1)
    w.close()


def test_the_brake_holds(world):
    start = world.joint_positions()
    world.step(100)  # brakes engaged by default (firmware OFF)
    settled = world.joint_positions()
    world.step(500)
    q = world.joint_positions()
    # The wrist links sag once by the DAUJ transmission's give (gravity / K, about 1e-4 rad).
    assert max(abs(q[n] - start[n]) for n in world.joint_names) < 3e-4
    assert max(abs(q[n] - settled[n]) for n in world.joint_names) < 1e-6


def test_drive_friction_has_stiction(world):
    """Truth friction of the MRR2 elbow (Table 6-1, about 15 / 19.6 N*m breakaway)."""
    plant = world.plants["elbow"]
    static_pos = plant.friction.breakaway(1.0, plant.position, 0.0)
    static_neg = plant.friction.breakaway(-1.0, plant.position, 0.0)
    assert 10.0 < static_pos < 25.0 and 10.0 < static_neg < 25.0
    for extra, moves in ((0.8, False), (1.3, True)):
        world.reset()
        start = world.joint_positions()["elbow"]
        for _ in range(400):
            torques = _gravity_torques(world)
            torques["elbow"] += extra * static_pos
            world.set_motor_torques(torques)
            world.step()
        moved = world.joint_positions()["elbow"] - start
        assert (abs(moved) > 0.01) is moves, f"extra {extra}: moved {moved}"
        if moves:
            assert moved > 0.0
        if not moves:
            # Stuck: the friction takes the extra torque, the torque sensor (tau_s = tau_m -
            # tau_f) reads what holds the link, its gravity load.
            assert plant.friction_torque == pytest.approx(extra * static_pos, rel=0.05)
            gravity = _gravity_torques(world)["elbow"]
            assert plant.measure().output_torque == pytest.approx(gravity, abs=0.05 * static_pos)


def test_grasp_refuses_far_from_the_knob_and_attaches_near(world):
    world.reset(cart=CartPose(1.0, KNOB_R, math.pi / 2))
    with pytest.raises(GraspError, match="mm from the knob"):
        world.grasp()
    assert not world.grasped
    world.reset()
    distance = world.grasp()
    assert distance < 1e-6 and world.grasped
    assert world.door_truth().grasped
    assert world.release() and not world.grasped
    assert world.knob_wrench()[0].tolist() == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("stiffness", [5.0e3, 0.0], ids=["compliant", "rigid"])
def test_knob_wrench_is_the_grips_hold_on_the_knob_in_the_tool_frame(stiffness):
    w = World(
        WorldParams(door=DoorParams(friction_moment=0.0), gravity=0.0, grip_stiffness=stiffness)
    )
    try:
        # Let the door swing both ways so the stop takes no load, hold the arm on its brakes.
        pb.changeDynamics(
            w.door.body, 0, jointLowerLimit=-1.0, jointUpperLimit=1.0, physicsClientId=w.client
        )
        w.grasp()
        hinge_moments = {}
        for pull in (0.0, 15.0):
            moments = []
            for step in range(600):
                w.door.apply_knob_force([pull, 0.0, 0.0])  # an outside pull, opening
                w.step()
                if step < 300:
                    continue  # averaged over the last 0.3 s: the compliant grip rings
                force, torque = w.knob_wrench()
                _, R = w.tool_pose()
                knob = w.door.knob_position()
                # Moment of the gripper's wrench on the knob about the hinge axis (-z, opening)
                moment = np.cross(knob, R @ force) + R @ torque
                moments.append(float(moment @ [0.0, 0.0, -1.0]))
            hinge_moments[pull] = float(np.mean(moments))
        # the arm on its brakes holds the door, up to the fingers' deflection F / k
        assert abs(w.door.angle) < 1e-3 + (15.0 / stiffness / KNOB_R if stiffness else 0.0)
        # The gripper balances the outside pull's moment F r about the hinge (the split
        # between force and moment at a fixed grasp is the solver's, the moment is not).
        delta = hinge_moments[15.0] - hinge_moments[0.0]
        assert delta == pytest.approx(-15.0 * KNOB_R, rel=0.05)
    finally:
        w.close()


def test_cart_pose_and_drive(world):
    world.set_cart_pose(CartPose(1.5, 0.3, 0.0))
    pose = world.cart_pose()
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((1.5, 0.3, 0.0))
    world.reset()
    start = world.cart_pose()
    world.set_cart_velocity(0.0, 0.1)  # forward: along mrr_base +y, towards the door (-x)
    world.step(1000)
    pose = world.cart_pose()
    assert pose.x == pytest.approx(start.x - 0.1, abs=1e-6)
    assert pose.y == pytest.approx(start.y, abs=1e-6)
    with pytest.raises(SimConfigError):
        world.set_cart_velocity(5.0)


def test_the_mirrored_door_gets_the_reflected_placement_and_the_tool_on_its_knob():
    """Issue 25's mirrored door (hinge on the right): the cart stands at the reflected App. B
    placement (y = -r), the arm at the same App. B joint angles, and the tool is on the knob at
    (0, -r, H) with the gripper axis into the door; the placement the demo gives (the waist
    start reversed) keeps every joint within its limits, as the thesis door's does."""
    from mrr_sim.scenario import DoorCase, cart_placement, knob_pose_in_base, start_posture

    door = DoorParams(hinge_side="right")
    w = World(WorldParams(door=door))
    try:
        assert w.cart_pose().y == pytest.approx(-KNOB_R)
        position, R = w.tool_pose()
        assert np.allclose(position, [0.0, -KNOB_R, KNOB_H], atol=1e-6)
        assert np.allclose(R[:, 1], [-1.0, 0.0, 0.0], atol=1e-6)
        assert w.knob_distance() < 1e-6
    finally:
        w.close()
    assembly = mrr_description.get_assembly("thesis_arm")
    distances = {}
    for hinge_side in ("left", "right"):
        case = DoorCase(hinge_side=hinge_side)
        cart = cart_placement(case)
        joints = start_posture(case)
        w = World(WorldParams(door=DoorParams(hinge_side=hinge_side), cart=CartPose(*cart),
                              joints=joints))  # fmt: skip
        try:
            distances[hinge_side] = w.knob_distance()
            knob = knob_pose_in_base(cart, KNOB_R, KNOB_H, case.side)
            base = np.eye(4)
            c, s = math.cos(cart[2]), math.sin(cart[2])
            base[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
            base[:2, 3] = cart[:2]
            assert np.allclose((base @ knob)[:3, 3], w.door.knob_position(), atol=1e-6)
            for name, value in joints.items():
                info = assembly.joint(name)
                assert info.lower <= value <= info.upper, (hinge_side, name)
        finally:
            w.close()
    # the start posture is the App. B one turned at the waist: a few mm off, the same for both
    assert distances["right"] == pytest.approx(distances["left"], abs=1e-6)
    assert distances["left"] < 0.01
    assert start_posture(DoorCase(hinge_side="right"))["waist"] == pytest.approx(
        -start_posture(DoorCase())["waist"]
    )


@pytest.mark.parametrize("hinge_side", ["left", "right"])
def test_door_opens_with_the_arm_attached(hinge_side):
    """A constant pull from the arm (tau = J_b^T F_b on the tool) opens the door (5.1), the
    mirrored one as well."""
    w = World(WorldParams(joint_friction=False, wrist="identity",
                          door=DoorParams(hinge_side=hinge_side)))  # fmt: skip
    model = pin.buildModelFromXML(mrr_description.load("thesis_arm"))
    data = model.createData()
    tool = model.getFrameId("tool")
    names = list(model.names)[1:]
    try:
        w.grasp()
        pull = np.array([0.0, -40.0, 0.0, 0.0, 0.0, 0.0])  # 40 N towards the cart, tool frame
        for _ in range(1500):
            q = np.array([w.joint_positions()[n] for n in names])
            J = pin.computeFrameJacobian(model, data, q, tool, pin.ReferenceFrame.LOCAL)
            tau = pin.computeGeneralizedGravity(model, data, q) + J.T @ pull
            damping = -2.0 * np.array([w.joint_velocities()[n] for n in names])
            w.set_motor_torques(dict(zip(names, tau + damping, strict=True)))
            w.step()
        assert w.door.angle > 2.0 * math.pi / 180.0  # 40 N * 0.8 m = 32 N*m > M_f = 18 N*m
    finally:
        w.close()


def test_snapshot_png(world):
    image = world.render(160, 120)
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    assert image.std() > 5.0  # not a blank picture
    data = png_bytes(image)
    assert data.startswith(b"\x89PNG\r\n\x1a\n")
    start = data.index(b"IDAT") + 4
    length = int.from_bytes(data[start - 8 : start - 4], "big")
    raw = zlib.decompress(data[start : start + length])
    assert len(raw) == 120 * (1 + 160 * 3)


def test_world_parameters_are_checked():
    with pytest.raises(SimConfigError, match="time_step"):
        World(WorldParams(time_step=0.5))
    with pytest.raises(SimConfigError, match="friction_moment"):
        World(WorldParams(door=DoorParams(friction_moment=40.0)))


def test_dauj_wrist_follows_its_motors(world):
    """wrist_yaw / wrist_pitch are where (4-11)..(4-15) put them for the motor angles."""
    from mrr_wrist import dauj

    wrist = world.wrist
    assert wrist is not None
    m1, m3 = wrist.motors
    # Brakes off, motor torques just above the MRR2 breakaway levels (15 / 19.6 N*m).
    m1.apply(17.0, False)
    m3.apply(-21.5, False)
    world.step(80)
    m1.apply(0.0, True)  # brakes on: the motors stop, the wrist settles where they are
    m3.apply(0.0, True)
    world.step(50)
    theta1, theta3 = dauj.module_to_motor_angles(m1.position, m3.position)
    pitch, yaw = dauj.forward(theta1, theta3, dauj.DEFAULT_PHI)
    q = world.joint_positions()
    assert abs(m1.position) + abs(m3.position) > 0.01  # they did move
    # ... up to the transmission's give under the wrist's weight (gravity / K, ~1e-4 rad)
    assert q["wrist_pitch"] == pytest.approx(dauj.PITCH_SIGN * pitch, abs=5e-4)
    assert q["wrist_yaw"] == pytest.approx(dauj.YAW_SIGN * yaw, abs=5e-4)


def test_dauj_motors_carry_the_wrist_load_by_eq_4_28(world):
    from mrr_wrist import dauj

    world.step(200)  # everything on its brakes; the mechanism holds the wrist links
    wrist = world.wrist
    gravity = _gravity_torques(world)
    # The load the motors see is the gravity torque of the wrist joints mapped by (4-28).
    theta1, theta3 = dauj.module_to_motor_angles(*(m.position for m in wrist.motors))
    pitch_g, yaw_g = dauj.arm_joints_to_dauj(gravity["wrist_yaw"], gravity["wrist_pitch"])
    tau1, tau3 = dauj.motor_torques(theta1, theta3, pitch_g, yaw_g, dauj.DEFAULT_PHI)
    joints = [world.plants[j] for j in ("wrist_yaw", "wrist_pitch")]
    wrist.before_physics(
        world.params.time_step, [p.position for p in joints], [p.velocity for p in joints]
    )
    assert -wrist.motors[0].external_torque == pytest.approx(tau1, abs=0.05 + 0.05 * abs(tau1))
    assert -wrist.motors[1].external_torque == pytest.approx(tau3, abs=0.05 + 0.05 * abs(tau3))
    assert abs(tau1) + abs(tau3) > 0.05  # a real load, not zero against zero


@pytest.mark.parametrize("assembly", ["thesis_arm", "thesis_arm_no_roll"])
def test_a_braked_arm_stays_put_whatever_sits_outboard_of_the_wrist(assembly):
    """A DAUJ wrist at the end of the chain (nothing outboard) once diverged: the explicit
    transmission's nominal K and B are too stiff for its 1e-3 kg·m² links at the 1 ms step, and
    the braked arm read over 1000 N·m. The transmission is fitted to the links it drives."""
    w = World(WorldParams(assembly=assembly))
    try:
        start = {n: p.measure().position for n, p in w.plants.items()}
        for plant in w.plants.values():
            plant.apply(0.0, True)
        w.step(1000)
        for name, plant in w.plants.items():
            m = plant.measure()
            assert abs(m.position - start[name]) < 1e-3, name
            assert abs(m.output_torque) < 40.0, name  # gravity only: tens of N·m at most
        if assembly == "thesis_arm":  # the nominal transmission where the links allow it
            assert list(w.wrist.stiffness) == [2000.0, 2000.0]
            assert list(w.wrist.damping) == [6.0, 6.0]
    finally:
        w.close()


def test_knob_force_peak_is_the_largest_of_every_physics_step_since_the_last_take():
    world = _held_door_world()
    world.grasp()
    assert world.take_knob_force_peak() == 0.0  # nothing stepped since the grasp
    rng = np.random.default_rng(3)
    largest = 0.0
    for step in range(200):
        # an outside push that changes every 20 ms: the peak falls between 100 Hz samples
        if step % 20 == 0:
            push = float(rng.uniform(-40.0, 40.0))
        world.door.apply_knob_force([push, 0.0, 0.0])
        world.step()
        largest = max(largest, float(np.linalg.norm(world.knob_wrench()[0])))
    assert largest > 1.0
    assert world.take_knob_force_peak() == pytest.approx(largest, rel=1e-9)
    assert world.take_knob_force_peak() == 0.0  # taken: it starts again from zero
    world.release()
    world.step(10)
    assert world.take_knob_force_peak() == 0.0  # not grasped: no knob force
    world.close()


def _held_door_world(**params) -> World:
    """No friction, no gravity, a door free both ways, the arm on its brakes (as above)."""
    w = World(WorldParams(door=DoorParams(friction_moment=0.0), gravity=0.0, **params))
    pb.changeDynamics(
        w.door.body, 0, jointLowerLimit=-1.0, jointUpperLimit=1.0, physicsClientId=w.client
    )
    return w


@pytest.mark.parametrize("stiffness", [5.0e3, 0.0], ids=["compliant", "rigid"])
def test_the_grip_closes_over_its_closing_time_and_holds_at_most_its_grip_force(stiffness):
    """Issue 23: the grip ramps from 0 to grip_force over grasp_closing_time; an outside pull
    on the knob is held once the grip is closed, and one beyond the grip force slips (the door
    turns in the closed gripper). The compliant fingers (default) hold it at the spring's
    deflection, F / k; the rigid constraint limits each axis, so up to sqrt(3) times."""
    w = _held_door_world(grip_force=50.0, grasp_closing_time=0.2, grip_stiffness=stiffness)
    cap = 50.0 if stiffness else math.sqrt(3.0) * 50.0
    try:
        w.grasp()
        assert w.grasped and not w.grasp_closed
        assert w.grasp_closing_end() == pytest.approx(w.time + 0.2)
        forces = []
        for _ in range(400):
            w.door.apply_knob_force([30.0, 0.0, 0.0])
            w.step()
            forces.append(float(np.linalg.norm(w.knob_wrench()[0])))
            if len(forces) <= 100:  # within the first half of the closing: at most half the grip
                assert forces[-1] <= cap * len(forces) / 200.0 + 0.1
        assert w.grasp_closed
        held = w.door.angle
        w.step(200)  # the pull goes on; the closed grip holds it
        forces = []
        for _ in range(400):
            w.door.apply_knob_force([30.0, 0.0, 0.0])
            w.step()
            forces.append(float(np.linalg.norm(w.knob_wrench()[0])))
        # within twice the spring's static deflection (it rings on this frictionless door)
        give = 2.0 * 30.0 / stiffness / KNOB_R if stiffness else 0.0
        assert abs(w.door.angle - held) < 1e-3 + give
        assert float(np.mean(forces)) == pytest.approx(30.0, rel=0.15)
        for _ in range(300):  # beyond the grip force: it slips
            w.door.apply_knob_force([90.0, 0.0, 0.0])
            w.step()
        assert abs(w.door.angle - held) > 0.005  # it turned 8 mrad in 0.3 s (rigid)
        assert float(np.linalg.norm(w.knob_wrench()[0])) <= cap + 0.1
    finally:
        w.close()


@pytest.mark.parametrize("height", [0.85, 1.01, 1.15])
def test_every_knob_height_of_issue_25_has_a_placement_within_the_joint_limits(height):
    """A knob at 1.135 m put the design App. B pose's wrist pitch at 31.4 deg, past its 30, and
    the sim fell back to a zero pose the arm could not hold: the placement searches the nearest
    Theta1_0 instead. The thesis's 1.01 m keeps the design angle (wrist pitch 6.6 deg)."""
    assembly = mrr_description.get_assembly("thesis_arm")
    door = DoorParams(knob_height=height)
    placement = app_b_placement_near(assembly, door)
    for name, value in placement.joints.items():
        info = assembly.joint(name)
        assert info.lower <= value <= info.upper, name
    if height == 1.01:
        assert placement == app_b_placement(assembly, door)
        assert math.degrees(placement.joints["wrist_pitch"]) == pytest.approx(6.6, abs=0.1)
    with pytest.raises(SimConfigError, match=r"no App\. B placement"):
        app_b_placement_near(assembly, DoorParams(knob_height=1.9))
