"""The PyBullet world of the door case study: arm on its cart, door, ground. No rclpy.

World frame: the door frame of elbowink2.m (App. B), see :mod:`mrr_sim.door`: origin where
the hinge axis meets the ground, z up, closed door in the plane x = 0 along +y, knob on the +x
face. The arm is the ``mrr_description`` assembly; its base frame ``mrr_base`` (on the waist
axis at ground level) is placed by the cart pose (x, y, yaw) in the world.

Physics: a fixed step (1 kHz by default). Every actuated joint is torque-controlled: PyBullet's
default joint motors are disabled, each step applies the motor torque the module firmware
commands (:class:`BulletJointPlant`, the :class:`mrr_sim.joint_plant.Plant` protocol), and
the drive's friction (``mrr_sim.joint_friction`` truth, where the description names a class)
acts as a velocity motor with target 0 whose force limit is the friction level: that is
Coulomb friction with stiction, solved implicitly with the rest of the dynamics. An engaged
brake locks the joint with a stiff position motor. The drive's reflected rotor inertia J_m (the
plant contract's, ``module_classes.yaml``'s ``rotor_inertia``) is added to the driven link about
the joint axis, since PyBullet has no joint armature; the URDF keeps the masses of 5.4.1. To
keep the link's tensor physical (PyBullet ignores one that is not), one transverse moment rises
with it: up to J_m across the axis of a light link, which a real rotor geared 1:100 has about
10^4 times less of (the price of having no armature).
"""

from __future__ import annotations

import math
import struct
import tempfile
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mrr_description
import numpy as np
import pybullet as pb
from mrr_description import Assembly
from mrr_model.modules import module_class as module_class_model

from mrr_sim.door import Door, DoorParams
from mrr_sim.gripper import (
    CompliantGrip,
    GripGains,
    RigidGrip,
    fit_to_step,
    tool_effective_inertia,
)
from mrr_sim.joint_friction import JointFriction, module_friction
from mrr_sim.joint_plant import JointMeasurement, JointPlant
from mrr_sim.pybullet_wrist import DaujWrist
from mrr_sim.sim_errors import GraspError, SimConfigError

DEG = math.pi / 180.0
#: Force limit of the friction motor while the brake is engaged, N·m (holds any drive torque).
BRAKE_HOLDING_TORQUE = 5000.0
#: Below this speed a joint counts as at rest for the choice of the breakaway level, rad/s.
REST_VELOCITY = 1e-4
#: App. B design parameters of elbowink2.m: initial Theta1 and Theta2 (thesis angles).
APP_B_THETA1 = 63.0 * DEG
APP_B_THETA2 = -45.0 * DEG


@dataclass(frozen=True)
class CartPose:
    """Pose of ``mrr_base`` in the world: position (m) on the ground and yaw about z (rad)."""

    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class Placement:
    """Initial arm joint positions (rad, by joint name) and the cart pose."""

    joints: dict[str, float]
    cart: CartPose


def app_b_placement(
    assembly: Assembly,
    door: DoorParams,
    theta1: float = APP_B_THETA1,
    theta2: float = APP_B_THETA2,
) -> Placement:
    """The thesis's initial placement (App. B, elbowink2.m at door angle 0).

    The cart stands in front of the knob, its arm axis on the door normal through the knob at
    the horizontal distance c + LL, LL = L1 cos(Theta1_0) + L2 cos(Theta1_0 + Theta2_0) with the
    design angles Theta1_0 = 63 deg, Theta2_0 = -45 deg. The arm then reaches the handle point
    H (the wrist centre, c = the gripper length in front of the knob, at knob height) by the
    script's inverse kinematics; its joint angles map onto the URDF joints as elbow2.m does:
    waist = Phi = 0, shoulder = -T1, elbow = -T2, wrist_yaw = -(Phi + Rho) = 0,
    wrist_pitch = T1 + T2 (the gripper horizontal, normal to the door), gripper_roll = 0.

    Args:
        assembly: an arm with joints waist, shoulder, elbow and frames wrist_center, tool.
        door: the door (knob radius and height).
        theta1: design Theta1_0, rad.
        theta2: design Theta2_0, rad.

    Returns:
        The joint positions and the cart pose (``mrr_base`` +y pointing at the door, -x).

    Raises:
        SimConfigError: the assembly lacks those joints/frames, or H is out of reach.
    """
    try:
        shoulder = np.array(assembly.joint("shoulder").position)
        elbow = np.array(assembly.joint("elbow").position)
        wrist = np.array(assembly.frame_positions["wrist_center"])
        tool = np.array(assembly.frame_positions["tool"])
    except (mrr_description.UnknownJoint, KeyError) as exc:
        raise SimConfigError(
            f"assembly '{assembly.name}' has no App. B placement (needs joints shoulder, elbow "
            f"and frames wrist_center, tool); give the cart pose and joints explicitly"
        ) from exc
    l0 = float(shoulder[2])
    l1 = float(np.linalg.norm(elbow - shoulder))
    l2 = float(np.linalg.norm(wrist - elbow))
    c = float(np.linalg.norm(tool - wrist))
    reach = l1 * math.cos(theta1) + l2 * math.cos(theta1 + theta2)  # LL
    dh = door.knob_height - l0
    # elbowink2.m: k1 sin T + k2 cos T = k3 with k1 = dH/LL, k2 = 1.
    k1, k3 = dh / reach, (l1**2 + reach**2 + dh**2 - l2**2) / (2.0 * l1 * reach)
    disc = k1**2 + 1.0 - k3**2
    if disc < 0.0:
        raise SimConfigError(f"the handle point is out of reach (LL={reach:.3f} m, dH={dh:.3f} m)")
    t1 = math.atan2(k1, 1.0) + math.atan2(math.sqrt(disc), k3)
    t2 = math.asin((dh - l1 * math.sin(t1)) / l2) - t1
    joints = {name: 0.0 for name in assembly.joint_names}
    joints.update({"shoulder": -t1, "elbow": -t2})
    if "wrist_pitch" in joints:
        joints["wrist_pitch"] = t1 + t2
    for name, value in joints.items():
        info = assembly.joint(name)
        if not info.lower <= value <= info.upper:
            raise SimConfigError(
                f"App. B pose puts {name} at {math.degrees(value):.1f} deg, outside its limits"
            )
    # mrr_base +y (the arm's zero direction) points at the door (-x): yaw = +90 deg.
    cart = CartPose(x=c + reach, y=door.side * door.knob_radius, yaw=math.pi / 2.0)
    return Placement(joints=joints, cart=cart)


#: Offsets from the design Theta1_0 tried in turn when it puts a joint out of its limits, deg:
#: a knob far above or below the thesis's 1.01 m takes the App. B pose's wrist pitch (Theta1 +
#: Theta2) past its +-30 deg, and the nearest Theta1_0 that keeps every joint in its limits
#: sets the cart's distance instead (issue 25's knob heights, 0.85-1.15 m).
APP_B_THETA1_SEARCH_DEG = (0.0, -3.0, 3.0, -6.0, 6.0, -9.0, 9.0, -12.0, 12.0, -15.0, 15.0)


def app_b_placement_near(
    assembly: Assembly, door: DoorParams, theta1: float = APP_B_THETA1
) -> Placement:
    """:func:`app_b_placement` at ``theta1`` (rad), else at the nearest angle that has one.

    Raises:
        SimConfigError: no angle of :data:`APP_B_THETA1_SEARCH_DEG` gives a placement.
    """
    refusals = []
    for offset in APP_B_THETA1_SEARCH_DEG:
        try:
            return app_b_placement(assembly, door, theta1 + math.radians(offset))
        except SimConfigError as exc:
            refusals.append(f"{math.degrees(theta1) + offset:g} deg: {exc}")
    raise SimConfigError(
        f"no App. B placement reaches a knob at {door.knob_height:.3f} m "
        f"({'; '.join(refusals[:2])}; ...)"
    )


def default_placement(assembly: Assembly, door: DoorParams) -> Placement:
    """App. B placement when the arm has the thesis's joints, else zero pose 1.2 m from the door.

    The App. B placement is :func:`app_b_placement_near`'s: the design Theta1_0 or the nearest
    angle that keeps every joint in its limits.

    Raises:
        SimConfigError: never for the fallback; see :func:`app_b_placement`.
    """
    try:
        return app_b_placement_near(assembly, door)
    except SimConfigError:
        joints = {name: 0.0 for name in assembly.joint_names}
        cart = CartPose(x=1.2, y=door.side * door.knob_radius, yaw=math.pi / 2.0)
        return Placement(joints, cart)


@dataclass(frozen=True)
class WorldParams:
    """Everything the world is built from. The supervisor never sees these.

    Attributes:
        assembly: ``mrr_description`` assembly name or YAML path.
        door: door geometry and pivot friction.
        cart: cart pose; None = the App. B placement.
        joints: initial joint positions by name, rad; None = the App. B pose (missing names 0).
        time_step: physics step, s (1 kHz).
        gravity: m/s^2, along -z.
        grasp_tolerance: largest tool-to-knob distance at which a grasp is accepted, m.
        grip_force: the gripper's holding force once closed, N: the grasp constraint's force
            limit (a pull beyond it slips, as fingers do). PyBullet limits each of the
            constraint's axes, so a force along a diagonal may reach sqrt(3) times it.
        grasp_closing_time: how long the fingers take to close, s: the constraint's force limit
            ramps from 0 to ``grip_force`` over it (0: closed at once, a rigid grasp).
        joint_friction: apply the drives' truth friction (off: frictionless joints).
        ground: add a ground plane.
        wrist: how the two DAUJ motor modules drive wrist_yaw / wrist_pitch: ``"dauj"``, the
            DAUJ relations of ``mrr_wrist`` (:mod:`mrr_sim.pybullet_wrist`), or ``"identity"``,
            motor k drives joint k (wrist_m1 -> wrist_yaw, wrist_m3 -> wrist_pitch).
    """

    assembly: str = mrr_description.DEFAULT_ASSEMBLY
    door: DoorParams = field(default_factory=DoorParams)
    cart: CartPose | None = None
    joints: Mapping[str, float] | None = None
    time_step: float = 1e-3
    gravity: float = 9.81
    grasp_tolerance: float = 0.02
    grip_force: float = 150.0
    grasp_closing_time: float = 0.3
    grip_stiffness: float = 5.0e3
    grip_damping: float = 50.0
    grip_rotational_stiffness: float = 200.0
    grip_rotational_damping: float = 0.1
    joint_friction: bool = True
    ground: bool = True
    wrist: str = "dauj"

    def validate(self) -> None:
        """Raise :class:`SimConfigError` on a parameter out of range."""
        if not 1e-4 <= self.time_step <= 1e-2:
            raise SimConfigError(f"time_step {self.time_step} s is out of range 1e-4..1e-2")
        if not 0.0 <= self.gravity <= 20.0:
            raise SimConfigError(f"gravity {self.gravity} m/s^2 is out of range 0..20")
        if self.wrist not in ("dauj", "identity"):
            raise SimConfigError(f"wrist must be 'dauj' or 'identity', got {self.wrist!r}")
        if not 0.0 < self.grasp_tolerance <= 0.2:
            raise SimConfigError(f"grasp_tolerance {self.grasp_tolerance} m is out of range")
        if not 1.0 <= self.grip_force <= 5000.0:
            raise SimConfigError(f"grip_force {self.grip_force} N is out of range 1..5000")
        if not 0.0 <= self.grasp_closing_time <= 5.0:
            raise SimConfigError(
                f"grasp_closing_time {self.grasp_closing_time} s is out of range 0..5"
            )
        for name, value, top in (
            ("grip_stiffness", self.grip_stiffness, 1e6),
            ("grip_damping", self.grip_damping, 1e4),
            ("grip_rotational_stiffness", self.grip_rotational_stiffness, 1e5),
            ("grip_rotational_damping", self.grip_rotational_damping, 1e3),
        ):
            if not 0.0 <= value <= top:
                raise SimConfigError(f"{name} {value} is out of range 0..{top:g}")
        self.door.validate()


@dataclass(frozen=True)
class DoorTruth:
    """Ground truth of the door, for evaluation only.

    Attributes:
        angle: door angle, rad (0 closed).
        velocity: rad/s.
        force: force the gripper applies to the knob, in the ``tool`` frame, N (zero when not
            grasped). Pulling the door open at the App. B pose is a force along -y of ``tool``.
        torque: moment the gripper applies to the knob about the tool point, ``tool`` frame, N·m.
        grasped: whether the grasp constraint is attached.
    """

    angle: float
    velocity: float
    force: tuple[float, float, float]
    torque: tuple[float, float, float]
    grasped: bool


class BulletJointPlant:
    """One actuated URDF joint as the firmware's plant (``mrr_sim.joint_plant.Plant``).

    The firmware sets the motor torque and the brake (:meth:`apply`); the world applies them in
    its next step. :meth:`measure` returns the truth after the last step; the output torque
    sensor reads tau_s = tau_m - tau_f - J_m q_dd, as in the plant contract.
    """

    def __init__(
        self,
        world: World,
        name: str,
        index: int,
        friction: JointFriction | None,
        rotor_inertia: float = 0.0,
    ):
        self.world = world
        self.name = name
        self.index = index
        self.friction = friction
        self.rotor_inertia = rotor_inertia
        self.acceleration = 0.0
        self.motor_torque = 0.0
        self.brake_engaged = True
        self.position = 0.0
        self.velocity = 0.0
        self.friction_torque = 0.0  # tau_f: the drive friction (or brake) reaction, N·m
        self._last_motor_torque = 0.0
        self.brake_position: float | None = None  # where the engaged brake locked, rad

    def measure(self) -> JointMeasurement:
        """True state after the last step (position rad, velocity rad/s, tau_s N·m)."""
        return JointMeasurement(
            self.position,
            self.velocity,
            self._last_motor_torque - self.friction_torque - self.rotor_inertia * self.acceleration,
        )

    def apply(self, motor_torque: float, brake_engaged: bool) -> None:
        """Set tau_m (N·m, output side) and the brake for the next step."""
        if not math.isfinite(motor_torque):
            raise ValueError(f"motor torque of {self.name} must be finite, got {motor_torque}")
        self.motor_torque = float(motor_torque)
        self.brake_engaged = bool(brake_engaged)

    def friction_limit(self) -> float:
        """Force limit of the friction motor for the coming step, N·m."""
        if self.brake_engaged:
            return BRAKE_HOLDING_TORQUE
        if self.friction is None:
            return 0.0
        now = self.world.time
        if abs(self.velocity) > REST_VELOCITY:
            sign = math.copysign(1.0, self.velocity)
            return self.friction.params.level(sign, abs(self.velocity), self.position, now)
        # At rest: the way the drive pushes is the new motor torque against the load the
        # friction balanced in the last step (tau_ext = -tau_m,old + tau_f,old).
        drive = self.motor_torque - self._last_motor_torque + self.friction_torque
        return self.friction.breakaway(1.0 if drive >= 0.0 else -1.0, self.position, now)


class World:
    """Arm, cart and door in one PyBullet client.

    Args:
        params: world parameters.
        gui: open the PyBullet GUI instead of DIRECT (needs a display).
    """

    def __init__(self, params: WorldParams | None = None, *, gui: bool = False) -> None:
        self.params = params or WorldParams()
        self.params.validate()
        try:
            self.assembly = mrr_description.get_assembly(self.params.assembly)
        except mrr_description.DescriptionError as exc:
            raise SimConfigError(str(exc)) from exc
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        self.time = 0.0
        self.steps = 0
        c = self.client
        pb.setTimeStep(self.params.time_step, physicsClientId=c)
        pb.setGravity(0.0, 0.0, -self.params.gravity, physicsClientId=c)
        self.ground = -1
        if self.params.ground:
            plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
            self.ground = pb.createMultiBody(0.0, plane, physicsClientId=c)
        self.door = Door(c, self.params.door)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"{self.assembly.name}.urdf"
            path.write_text(self.assembly.urdf(), encoding="utf-8")
            self.arm = pb.loadURDF(
                str(path),
                useFixedBase=True,
                flags=pb.URDF_USE_INERTIA_FROM_FILE,
                physicsClientId=c,
            )
        self._links: dict[str, int] = {}
        joint_index: dict[str, int] = {}
        for i in range(pb.getNumJoints(self.arm, physicsClientId=c)):
            info = pb.getJointInfo(self.arm, i, physicsClientId=c)
            joint_index[info[1].decode()] = i
            self._links[info[12].decode()] = i
        self.joint_names = self.assembly.joint_names
        self._indices = [joint_index[n] for n in self.joint_names]
        self.tool_link = self._links[self._tool_frame()]
        self.wrist: DaujWrist | None = None
        self._dauj_modules: list[str] = []
        self._dauj_joints: list[str] = []
        group = self._dauj_group()
        if group and self.params.wrist == "dauj":
            self._dauj_modules, self._dauj_joints = group
            first = self.assembly.can_module(self._dauj_modules[0])
            self.wrist = DaujWrist(
                c,
                self.arm,
                joint_index[self._dauj_joints[0]],
                joint_index[self._dauj_joints[1]],
                module_class=first.module_class,
                limits=(first.lower, first.upper),
                joint_friction=self.params.joint_friction,
            )
        self.plants: dict[str, BulletJointPlant] = {}
        for name, index in zip(self.joint_names, self._indices, strict=True):
            module_class = None if name in self._dauj_joints else self._module_class_for(name)
            rotor = module_class_model(module_class).rotor_inertia if module_class else 0.0
            friction = None
            if module_class and self.params.joint_friction:
                friction = JointFriction(module_friction(module_class))
            self.plants[name] = BulletJointPlant(self, name, index, friction, rotor)
            self._add_rotor_inertia(index, rotor)
        if self.wrist is not None:
            self.wrist.fit_transmission(self.params.time_step)
        self._torque_plants = [p for n, p in self.plants.items() if n not in self._dauj_joints]
        self._wrist_plants = [self.plants[j] for j in self._dauj_joints]  # (yaw, pitch)
        # Disable PyBullet's default joint motors: the drives are torque-controlled.
        pb.setJointMotorControlArray(
            self.arm,
            self._indices,
            pb.VELOCITY_CONTROL,
            forces=[0.0] * len(self._indices),
            physicsClientId=c,
        )
        self._disable_gripper_door_contacts()
        self._grip: CompliantGrip | RigidGrip | None = None
        self._knob_force_peak = 0.0
        self.cart_velocity = (0.0, 0.0, 0.0)
        self.placement = default_placement(self.assembly, self.params.door)
        self.reset()

    # ------------------------------------------------------------------ construction helpers
    def _tool_frame(self) -> str:
        frames = [f for f in self.assembly.frames if f == "tool"] or list(self.assembly.frames)
        if not frames:
            raise SimConfigError(f"assembly '{self.assembly.name}' declares no tool frame")
        return frames[-1]

    def _dauj_group(self) -> tuple[list[str], list[str]] | None:
        """(motor modules, (yaw, pitch) joints) of the DAUJ wrist, if the arm has one."""
        for module in self.assembly.can_modules:
            if module.module_type == "dauj_wrist" and len(module.joints) == 2:
                motors = [m.name for m in self.assembly.can_modules if m.joints == module.joints]
                if len(motors) == 2:
                    return motors, list(module.joints)
        return None

    def module_joint(self, module: str) -> str:
        """The URDF joint a CAN module drives in this sim.

        A module driving one joint drives that joint. The two DAUJ motors (``wrist_m1``,
        ``wrist_m3``) drive ``wrist_yaw`` and ``wrist_pitch`` through the coupled relations
        (4-11)..(4-16) in the real wrist; this sim uses the documented identity mapping
        instead: the k-th motor of a module group drives the k-th joint of the group
        (wrist_m1 -> wrist_yaw, wrist_m3 -> wrist_pitch), angle for angle and torque for torque.
        """
        info = self.assembly.can_module(module)
        if len(info.joints) == 1:
            return info.joints[0]
        group = [m.name for m in self.assembly.can_modules if m.joints == info.joints]
        return info.joints[group.index(module)]

    def module_plants(self) -> dict[str, BulletJointPlant | JointPlant]:
        """The plant of every CAN module, by module name.

        With ``wrist="dauj"`` the two wrist motors are :class:`~mrr_sim.joint_plant.JointPlant`
        motors of :class:`~mrr_sim.pybullet_wrist.DaujWrist`; otherwise every module's plant
        is the URDF joint of :meth:`module_joint`.
        """
        plants: dict[str, BulletJointPlant | JointPlant] = {}
        for name in self.assembly.can_module_names:
            if self.wrist is not None and name in self._dauj_modules:
                plants[name] = self.wrist.motors[self._dauj_modules.index(name)]
            else:
                plants[name] = self.plants[self.module_joint(name)]
        return plants

    def module_positions(self) -> dict[str, float]:
        """Every CAN module's output position in its own coordinate, rad."""
        return {name: plant.position for name, plant in self.module_plants().items()}

    def _module_class_for(self, joint: str) -> str | None:
        """Class ("large"/"mrr2") of the module driving ``joint`` (None: no module drives it)."""
        for module in self.assembly.can_modules:
            if self.module_joint(module.name) == joint:
                return module.module_class
        return None

    def _add_rotor_inertia(self, index: int, rotor: float) -> None:
        """Add J_m to the driven link's inertia about the joint axis (a principal axis).

        PyBullet gives the joint axis in the link's frame, which is its inertial frame. It also
        drops, without a word, an inertia tensor that is not physical (one principal moment
        above the sum of the other two) and then runs the link on a tiny default inertia: that
        is what J_m alone on the axis of a light link gives (the gripper roll's 0.2 kg hand
        took 4000 rad/s^2 from 1 N·m and stick-slipped at 1 kHz). So the smaller transverse
        moment is raised just enough to keep the tensor physical; a rotor does carry some
        inertia across its axis, if less (documented in the module docstring).
        """
        if rotor <= 0.0:
            return
        c = self.client
        info = pb.getDynamicsInfo(self.arm, index, physicsClientId=c)
        local = np.array(pb.getJointInfo(self.arm, index, physicsClientId=c)[13])
        principal = int(np.argmax(np.abs(local)))
        if abs(local[principal]) < 0.999:
            raise SimConfigError(
                f"joint {index}: its axis is not a principal axis of the link inertia; "
                "cannot add the rotor inertia"
            )
        inertia = np.array(info[2], dtype=float)
        inertia[principal] += rotor
        a, b = (k for k in range(3) if k != principal)
        deficit = inertia[principal] - inertia[a] - inertia[b]
        if deficit > 0.0:
            inertia[a if inertia[a] <= inertia[b] else b] += deficit
        pb.changeDynamics(self.arm, index, localInertiaDiagonal=inertia.tolist(), physicsClientId=c)

    def _disable_gripper_door_contacts(self) -> None:
        """The grasp is a constraint: the hand must not also collide with the door panel."""
        hand = [i for n, i in self._links.items() if n.startswith(self.joint_names[-1])]
        hand.append(self.tool_link)
        for link in hand:
            for door_link in (-1, Door.HINGE):
                pb.setCollisionFilterPair(
                    self.arm, self.door.body, link, door_link, 0, physicsClientId=self.client
                )

    # ------------------------------------------------------------------ state
    def reset(
        self,
        joints: Mapping[str, float] | None = None,
        cart: CartPose | None = None,
        *,
        keep_time: bool = False,
    ) -> None:
        """Back to the initial state: arm pose, cart pose, door closed, no grasp, time 0.

        Args:
            joints: joint positions by name, rad (default: the params' or App. B pose).
            cart: cart pose (default: the params' or the App. B placement).
            keep_time: keep the sim time running on (so a published clock never jumps back).
        """
        self.release()
        pose = dict(self.placement.joints)
        pose.update(self.params.joints or {})
        pose.update(joints or {})
        unknown = sorted(set(pose) - set(self.joint_names))
        if unknown:
            raise SimConfigError(
                f"unknown joints {unknown}; the arm has {', '.join(self.joint_names)}"
            )
        self.set_cart_pose(cart or self.params.cart or self.placement.cart)
        self.cart_velocity = (0.0, 0.0, 0.0)
        for name, plant in self.plants.items():
            pb.resetJointState(
                self.arm, plant.index, pose.get(name, 0.0), 0.0, physicsClientId=self.client
            )
            plant.apply(0.0, True)
            plant.friction_torque = 0.0
            plant._last_motor_torque = 0.0
            plant.brake_position = None
            plant.velocity = plant.acceleration = 0.0
        if self.wrist is not None:
            self.wrist.reset(*(pose.get(j, 0.0) for j in self._dauj_joints))
        self.door.reset(0.0)
        self.door.set_friction_moment(self.params.door.friction_moment)
        if not keep_time:
            self.time = 0.0
            self.steps = 0
        self._read_joints()

    def _read_joints(self) -> None:
        states = pb.getJointStates(self.arm, self._indices, physicsClientId=self.client)
        dt = self.params.time_step
        for plant, state in zip(self.plants.values(), states, strict=True):
            plant.position = float(state[0])
            plant.acceleration = (float(state[1]) - plant.velocity) / dt
            plant.velocity = float(state[1])
            plant.friction_torque = -float(state[3])

    def joint_positions(self) -> dict[str, float]:
        """Joint positions by name, rad."""
        return {n: p.position for n, p in self.plants.items()}

    def joint_velocities(self) -> dict[str, float]:
        """Joint velocities by name, rad/s."""
        return {n: p.velocity for n, p in self.plants.items()}

    def set_motor_torques(self, torques: Mapping[str, float], brake: bool = False) -> None:
        """Command motor torques directly (N·m by joint name), e.g. in tests without firmware."""
        for name, tau in torques.items():
            self.plants[name].apply(tau, brake)

    # ------------------------------------------------------------------ stepping
    def step(self, count: int = 1) -> None:
        """Advance the physics by ``count`` fixed steps."""
        c = self.client
        plants = self._torque_plants
        indices = [p.index for p in plants]
        for _ in range(count):
            limits = [p.friction_limit() for p in plants]
            # the motor's torque acts with the brake engaged too: the firmware hands it over
            # to the brake (brake_handover_time) and is at zero otherwise (as JointPlant)
            torques = [p.motor_torque for p in plants]
            pb.setJointMotorControlArray(
                self.arm,
                indices,
                pb.VELOCITY_CONTROL,
                targetVelocities=[0.0] * len(plants),
                forces=limits,
                physicsClientId=c,
            )
            for p in plants:
                if p.brake_engaged:
                    # The brake locks the output where it engaged: a stiff position motor,
                    # so the load cannot creep through it.
                    if p.brake_position is None:
                        p.brake_position = p.position
                    pb.setJointMotorControl2(
                        self.arm,
                        p.index,
                        pb.POSITION_CONTROL,
                        targetPosition=p.brake_position,
                        targetVelocity=0.0,
                        force=BRAKE_HOLDING_TORQUE,
                        positionGain=0.5,
                        velocityGain=1.0,
                        physicsClientId=c,
                    )
                else:
                    p.brake_position = None
            pb.setJointMotorControlArray(
                self.arm, indices, pb.TORQUE_CONTROL, forces=torques, physicsClientId=c
            )
            for p, tau in zip(plants, torques, strict=True):
                p._last_motor_torque = tau
            if self.wrist is not None:
                self.wrist.before_physics(
                    self.params.time_step,
                    [w.position for w in self._wrist_plants],
                    [w.velocity for w in self._wrist_plants],
                )
            if self.cart_velocity != (0.0, 0.0, 0.0):
                self._drive_cart(self.params.time_step)
            grip = self._grip
            if grip is not None:
                grip.apply(self.time)
            self.door.before_step()
            pb.stepSimulation(physicsClientId=c)
            if grip is not None:
                # every step's knob force, not only the published samples' (DoorState)
                self._knob_force_peak = max(self._knob_force_peak, grip.knob_force_size())
            self.steps += 1
            self.time = self.steps * self.params.time_step
            self._read_joints()

    # ------------------------------------------------------------------ cart
    def cart_pose(self) -> CartPose:
        """Current pose of ``mrr_base`` in the world."""
        position, quat = pb.getBasePositionAndOrientation(self.arm, physicsClientId=self.client)
        yaw = pb.getEulerFromQuaternion(quat)[2]
        return CartPose(float(position[0]), float(position[1]), float(yaw))

    def set_cart_pose(self, pose: CartPose) -> None:
        """Place ``mrr_base`` at (x, y) on the ground with ``yaw`` (rad)."""
        if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.yaw)):
            raise SimConfigError(f"cart pose must be finite, got {pose}")
        pb.resetBasePositionAndOrientation(
            self.arm,
            [pose.x, pose.y, 0.0],
            pb.getQuaternionFromEuler([0.0, 0.0, pose.yaw]),
            physicsClientId=self.client,
        )

    def set_cart_velocity(self, vx: float, vy: float = 0.0, yaw_rate: float = 0.0) -> None:
        """Drive the cart at a constant velocity until changed (all zero stops it).

        Args:
            vx: speed along mrr_base +x, m/s.
            vy: speed along mrr_base +y (the arm's zero direction, the cart's front), m/s.
            yaw_rate: turn rate about z, rad/s.
        """
        for value in (vx, vy, yaw_rate):
            if not math.isfinite(value) or abs(value) > 2.0:
                raise SimConfigError(f"cart speed {value} is not finite or above 2 m/s (rad/s)")
        self.cart_velocity = (float(vx), float(vy), float(yaw_rate))

    def _drive_cart(self, dt: float) -> None:
        pose = self.cart_pose()
        vx, vy, yaw_rate = self.cart_velocity
        s, c = math.sin(pose.yaw), math.cos(pose.yaw)
        dx = (c * vx - s * vy) * dt
        dy = (s * vx + c * vy) * dt
        self.set_cart_pose(CartPose(pose.x + dx, pose.y + dy, pose.yaw + yaw_rate * dt))

    # ------------------------------------------------------------------ tool, grasp, door
    def link_pose(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """World pose of an arm link frame (URDF link name): (position m, rotation matrix)."""
        state = pb.getLinkState(
            self.arm, self._links[link], computeForwardKinematics=True, physicsClientId=self.client
        )
        R = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.array(state[4]), R

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World pose of the tool frame: (position m, rotation matrix)."""
        state = pb.getLinkState(
            self.arm, self.tool_link, computeForwardKinematics=True, physicsClientId=self.client
        )
        return np.array(state[4]), np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)

    def knob_distance(self) -> float:
        """Distance from the tool point to the knob, m."""
        return float(np.linalg.norm(self.tool_pose()[0] - self.door.knob_position()))

    @property
    def grasped(self) -> bool:
        """Whether the gripper holds the knob."""
        return self._grip is not None

    @property
    def grasp_closed(self) -> bool:
        """Whether the gripper holds the knob with its full grip (the closing is over)."""
        return self._grip is not None and self._grip.closed(self.time)

    def grasp_closing_end(self) -> float | None:
        """Sim time at which the fingers' closing ends, s (None: not closing)."""
        if self._grip is None or self._grip.closed(self.time):
            return None
        return self._grip.start + self._grip.closing_time

    def grasp(self, tolerance: float | None = None) -> float:
        """Close the gripper on the knob, where tool and knob are now.

        The fingers (:mod:`mrr_sim.gripper`) hold the relative pose the tool and knob have at
        the call (no snap across the offset), with a grip that ramps up from 0 over
        ``grasp_closing_time`` to ``grip_force``: compliant fingers by default, the rigid
        constraint with ``grip_stiffness`` 0. ``grasp_tolerance`` bounds how far off the tool
        may be, and a grasp beyond it is refused with the distance.

        Args:
            tolerance: largest accepted distance, m (default: the params').

        Returns:
            The tool-to-knob distance at the grasp, m.

        Raises:
            GraspError: the tool is farther than the tolerance (the message gives both).
        """
        tol = self.params.grasp_tolerance if tolerance is None else tolerance
        distance = self.knob_distance()
        if distance > tol:
            raise GraspError(distance, tol)
        if self._grip is not None:
            return distance
        p, c = self.params, self.client
        bodies = (c, self.arm, self.tool_link, self.door.body, Door.HINGE)
        if p.grip_stiffness > 0.0:
            tool = pb.getLinkState(self.arm, self.tool_link, True, True, physicsClientId=c)
            point = pb.multiplyTransforms(*pb.invertTransform(tool[0], tool[1]), tool[4], tool[5])
            mass, inertia = tool_effective_inertia(c, self.arm, self.tool_link, point[0])
            nominal = GripGains(
                p.grip_stiffness,
                p.grip_damping,
                p.grip_rotational_stiffness,
                p.grip_rotational_damping,
            )
            gains = fit_to_step(nominal, mass, inertia, p.time_step)
            self._grip = CompliantGrip(
                *bodies, gains, p.grip_force, p.grasp_closing_time, self.time
            )
        else:
            self._grip = RigidGrip(*bodies, p.grip_force, p.grasp_closing_time, self.time)
        return distance

    def release(self) -> bool:
        """Open the gripper; returns whether it was holding the knob."""
        if self._grip is None:
            return False
        self._grip.remove()
        self._grip = None
        return True

    def take_knob_force_peak(self) -> float:
        """The largest |knob force| over the physics steps since the last call, N; then 0."""
        peak, self._knob_force_peak = self._knob_force_peak, 0.0
        return peak

    def knob_wrench(self) -> tuple[np.ndarray, np.ndarray]:
        """Wrench the gripper applies to the knob in the last physics step.

        Returns:
            (force N, moment N·m about the tool point), both in the ``tool`` frame; zeros when
            not grasped.
        """
        if self._grip is None:
            return np.zeros(3), np.zeros(3)
        force_world, torque_world = self._grip.wrench_on_knob()
        _, R = self.tool_pose()
        return R.T @ force_world, R.T @ torque_world

    def door_truth(self) -> DoorTruth:
        """Door angle, velocity and the knob wrench (tool frame)."""
        force, torque = self.knob_wrench()
        return DoorTruth(
            self.door.angle,
            self.door.velocity,
            (float(force[0]), float(force[1]), float(force[2])),
            (float(torque[0]), float(torque[1]), float(torque[2])),
            self.grasped,
        )

    # ------------------------------------------------------------------ pictures
    def render(
        self,
        width: int = 960,
        height: int = 720,
        *,
        target: Sequence[float] = (0.35, 0.55, 0.9),
        distance: float = 3.3,
        yaw: float = 50.0,
        pitch: float = -20.0,
    ) -> np.ndarray:
        """RGB image (height x width x 3, uint8) from PyBullet's CPU renderer (TinyRenderer).

        The camera looks at ``target`` (world, m) from ``distance`` m, ``yaw``/``pitch`` in deg.
        """
        view = pb.computeViewMatrixFromYawPitchRoll(
            list(target), distance, yaw, pitch, 0.0, 2, physicsClientId=self.client
        )
        projection = pb.computeProjectionMatrixFOV(
            50.0, width / height, 0.05, 20.0, physicsClientId=self.client
        )
        _, _, rgba, _, _ = pb.getCameraImage(
            width,
            height,
            view,
            projection,
            renderer=pb.ER_TINY_RENDERER,
            physicsClientId=self.client,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]

    def close(self) -> None:
        """Disconnect from PyBullet."""
        if self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)


def png_bytes(rgb: np.ndarray) -> bytes:
    """Encode an RGB uint8 image (H x W x 3) as PNG (no compression dependencies)."""
    height, width, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[row].tobytes() for row in range(height))

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw, 6))
        + chunk(b"IEND", b"")
    )
