"""The door task: stage machine, door-angle estimate, strategies and aborts.

The end-to-end tests run the task against a kinematic stand-in for the sim and the drivers
(:class:`KinematicDoorPlant`): modules switch modes after a delay, POSITION joints reach their
setpoints, and once the knob is grasped the arm is carried by the door (the closed chain is
solved by IK on the true door, which the task never sees). How far the door turns per cycle
depends on what the strategy commands: the force law's wrench against the pivot friction,
the multimode ACTIVE joint's setpoint, or the position baseline's commanded tool heading.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mrr_protocol.codec import Mode
from mrr_supervisor.door_strategies import AdaptivePull
from mrr_supervisor.door_task import (
    MULTIMODE_DEFAULT_ACTIVE_JOINT,
    TRANSITIONS,
    CartMoveRequest,
    DoorAngleEstimator,
    DoorGoal,
    DoorTask,
    DoorTaskConfig,
    GraspRequest,
    JointReading,
    ModeRequest,
    ReleaseRequest,
    Stage,
    Strategy,
    TaskOutput,
    cart_move_to_restore,
    check_transition,
    stage_modes,
    vertical_rotation_angle,
)
from mrr_supervisor.exceptions import ConfigError, IllegalTransition
from mrr_supervisor.force_control import estimate_tool_wrench
from mrr_supervisor.ik import IkOptions, offset_along_tool, solve_ik
from mrr_supervisor.model import ArmModel

READY = np.array([0.0, -1.0, 0.7, 0.0, 0.3, 0.0])
DT = 0.02  # s; the tests step the task at 50 Hz to stay fast


def rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def knob_pose() -> np.ndarray:
    """The thesis's placement (App. B): knob 0.734 m ahead of the waist axis, 1.01 m high."""
    g = np.eye(4)
    g[:3, 3] = [0.0, 0.734, 1.010]
    return g


@pytest.fixture(scope="module")
def arm(thesis_urdf: str) -> ArmModel:
    return ArmModel(thesis_urdf)


class KinematicDoorPlant:
    """Kinematic stand-in for sim + drivers (see the module docstring)."""

    #: The door's rate per N·m of pull moment above its friction, rad/s.
    RATE_PER_NM = 0.05

    def __init__(
        self,
        model: ArmModel,
        task: DoorTask,
        *,
        radius: float = 0.8,
        friction: float = 18.0,
        hinge_side: int = -1,
        mode_delay: float = 0.04,
        report_velocity: bool = False,
        report_torque: bool = False,
        knob: np.ndarray | None = None,
        cart_lag: float = 0.0,
        cart_turn_error: float = 0.0,
        odometry: bool = False,
    ) -> None:
        self.model = model
        # Each cart turn is off by this fraction of the command (a stall of the timed velocity
        # profile); with ``odometry`` the reply carries the turn the base really made.
        self.cart_turn_error = cart_turn_error
        self.odometry = odometry
        # The last cart_lag rad of each commanded cart turn arrive one cycle after the move's
        # reply (a base still turning when its odometry says done; the arm, passive, follows).
        self.cart_lag = cart_lag
        self._late_turn = 0.0
        self.report_velocity = report_velocity  # joint rates from the last step (else 0)
        # the torque sensors read the commanded TORQUE (statics: the arm has no mass); else 0
        self.report_torque = report_torque
        self.tau = np.zeros(len(model.joint_names))
        self._q_before: np.ndarray | None = None
        self.task = task
        self.radius = radius
        self.friction = friction
        self.opening = hinge_side  # rotation sense about +z that opens the door
        self.base = np.eye(4)  # mrr_base in the world (the world is the initial base frame)
        self.knob0 = knob_pose() if knob is None else knob
        self.pivot = self.knob0[:3, 3] + hinge_side * radius * self.knob0[:3, 0]
        self.door = 0.0
        start = offset_along_tool(self.knob0, -0.25)
        self.q = solve_ik(model, start, READY).q
        self.modes = dict.fromkeys(model.joint_names, Mode.POSITION)
        self.mode_delay = mode_delay
        self.scheduled: list[tuple[float, str, Mode]] = []
        self.grasped = False
        self.faults: dict[str, int] = {}
        self.frozen_stamps: dict[str, float] = {}
        self.ignore_modes: set[str] = set()
        self.refuse_grasp = False
        self.mismatch = 0.0  # largest commanded-vs-true knob distance while grasped, m
        self.history: list[tuple[Stage, float, float]] = []  # (stage, true, estimate)
        self.requests: list[object] = []

    def knob_in_base(self, angle: float) -> np.ndarray:
        turn = np.eye(4)
        turn[:3, :3] = rz(self.opening * angle)
        turn[:3, 3] = self.pivot - turn[:3, :3] @ self.pivot
        return np.linalg.inv(self.base) @ turn @ self.knob0

    def readings(self, now: float) -> dict[str, JointReading]:
        out = {}
        rates = np.zeros(len(self.q))
        if self.report_velocity and self._q_before is not None:
            rates = (self.q - self._q_before) / DT
        self._q_before = self.q.copy()
        for i, name in enumerate(self.model.joint_names):
            out[name] = JointReading(
                position=float(self.q[i]),
                velocity=float(rates[i]),
                torque=float(self.tau[i]) if self.report_torque else 0.0,
                mode=self.modes[name],
                stamp=self.frozen_stamps.get(name, now),
                fault_code=self.faults.get(name, 0),
                fault_message="injected by the test" if name in self.faults else "",
            )
        return out

    def follow_door(self, previous: float | None = None) -> None:
        """Carry the arm with the door; a door the arm cannot follow (a joint at its limit)
        is blocked by the arm: it stays at ``previous``."""
        result = solve_ik(self.model, self.knob_in_base(self.door), self.q, IkOptions(restarts=0))
        if result.success or previous is None:
            self.q = result.q
        else:
            self.door = previous

    def apply(self, now: float, out: TaskOutput) -> None:
        task = self.task
        # The task's estimate is from this cycle's readings, i.e. the door before this step.
        self.history.append((task.stage, self.door, task.door_angle))
        for request in out.requests:
            self.requests.append(request)
            if isinstance(request, ModeRequest):
                task.on_mode_result(request.joint, True, "ok")
                if request.joint not in self.ignore_modes:
                    self.scheduled.append((now + self.mode_delay, request.joint, request.mode))
            elif isinstance(request, GraspRequest):
                distance = np.linalg.norm(
                    self.model.tool_pose(self.q)[:3, 3] - self.knob_in_base(self.door)[:3, 3]
                )
                if self.refuse_grasp or distance > 0.01:
                    task.on_grasp_result(False, f"knob is {distance * 1e3:.0f} mm away")
                else:
                    self.grasped = True
                    task.on_grasp_result(True, "grasped")
            elif isinstance(request, ReleaseRequest):
                self.grasped = False
                task.on_release_result(True, "released")
            elif isinstance(request, CartMoveRequest):
                lag = math.copysign(min(self.cart_lag, abs(request.dyaw)), request.dyaw)
                self._late_turn = lag
                actual = request.dyaw * (1.0 + self.cart_turn_error)
                move = np.eye(4)
                move[:3, :3] = rz(actual - lag)
                move[:3, 3] = [request.dx, request.dy, 0.0]
                self.base = self.base @ move
                self.follow_door()
                task.on_cart_move_result(True, "moved", actual - lag if self.odometry else None)
        if self._late_turn and not any(isinstance(r, CartMoveRequest) for r in out.requests):
            late = np.eye(4)
            late[:3, :3] = rz(self._late_turn)
            self.base = self.base @ late
            self._late_turn = 0.0
            self.follow_door()
        due = [s for s in self.scheduled if s[0] <= now]
        self.scheduled = [s for s in self.scheduled if s[0] > now]
        for _, joint, mode in due:
            self.modes[joint] = mode
        commands = out.commands
        if not self.grasped:
            for i, name in enumerate(self.model.joint_names):
                if commands[name].mode is Mode.POSITION and self.modes[name] is (Mode.POSITION):
                    self.q[i] = commands[name].setpoint
        elif task.stage is Stage.PULL:
            self._open_door(commands)

    def _open_door(self, commands: dict) -> None:
        names = self.model.joint_names
        # A module acts on a command only if it was meant for the mode the module is in.
        modes = [self.modes[n] if commands[n].mode is self.modes[n] else Mode.OFF for n in names]
        strategy = self.task.goal.strategy
        torque_strategy = strategy in (Strategy.FORCE, Strategy.ADAPTIVE)
        if torque_strategy and all(m is Mode.TORQUE for m in modes):
            tau = np.array([commands[n].setpoint + commands[n].feedforward for n in names])
            self.tau = tau
            sample = self.model.evaluate(self.q)
            wrench = estimate_tool_wrench(sample, tau)
            # the pull is the force along the knob's true tangent (-y of the knob frame)
            pull = float(
                (sample.tool_pose[:3, :3] @ wrench[:3])
                @ (self.knob_in_base(self.door)[:3, :3] @ np.array([0.0, -1.0, 0.0]))
            )
            rate = self.RATE_PER_NM * max(0.0, pull * self.radius - self.friction)
            previous = self.door
            self.door += rate * DT
            self.follow_door(previous)
        elif strategy is Strategy.MULTIMODE:
            a = self.model.joint_index(self.task.active_joint)
            if commands[names[a]].mode is not Mode.POSITION:
                return
            want = commands[names[a]].setpoint
            for _ in range(20):  # the passive chain lets the door turn until joint a is there
                trial = self.door + math.radians(0.1)
                r = solve_ik(self.model, self.knob_in_base(trial), self.q, IkOptions(restarts=0))
                if not r.success or abs(r.q[a] - want) >= abs(self.q[a] - want):
                    break
                self.door, self.q = trial, r.q
        elif strategy is Strategy.POSITION and all(m is Mode.POSITION for m in modes):
            q_cmd = np.array([commands[n].setpoint for n in names])
            commanded = self.model.tool_pose(q_cmd)
            grasp = self.knob_in_base(0.0)
            turned = vertical_rotation_angle(commanded[:3, :3] @ grasp[:3, :3].T)
            previous = self.door
            self.door = max(self.door, self.opening * turned)
            self.follow_door(previous)
            true_knob = self.knob_in_base(self.door)[:3, 3]
            self.mismatch = max(self.mismatch, float(np.linalg.norm(commanded[:3, 3] - true_knob)))


def run(task: DoorTask, plant: KinematicDoorPlant, max_time: float = 120.0, hook=None) -> list:
    now = 0.0
    stages = [task.stage]
    out = None
    while now < max_time:
        out = task.step(now, plant.readings(now))
        if hook is not None:
            hook(now, task, plant)
        plant.apply(now, out)
        if task.stage is not stages[-1]:
            stages.append(task.stage)
        if out.result is not None and task.stage in (Stage.DONE, Stage.ABORTED):
            break
        now += DT
    return stages


# ------------------------------------------------------------------------ the stage table
def test_transition_table() -> None:
    check_transition(Stage.APPROACH, Stage.GRASP)
    check_transition(Stage.PULL, Stage.REPOSITION)
    check_transition(Stage.REPOSITION, Stage.PULL)
    with pytest.raises(IllegalTransition, match="approach -> pull") as err:
        check_transition(Stage.APPROACH, Stage.PULL)
    assert "grasp" in str(err.value) and err.value.source == "approach"
    with pytest.raises(IllegalTransition, match="terminal"):
        check_transition(Stage.DONE, Stage.APPROACH)
    for stage, targets in TRANSITIONS.items():
        if stage not in (Stage.DONE, Stage.ABORTED):
            assert Stage.ABORTED in targets  # every live stage can abort
        else:
            assert not targets


def test_modes_per_strategy_and_stage(arm: ArmModel) -> None:
    names = arm.joint_names
    assert MULTIMODE_DEFAULT_ACTIVE_JOINT == "shoulder"
    for strategy in Strategy:
        for stage in (Stage.APPROACH, Stage.GRASP, Stage.RELEASE, Stage.DONE, Stage.ABORTED):
            assert set(stage_modes(strategy, stage, names, "shoulder").values()) == {Mode.POSITION}
        assert set(stage_modes(strategy, Stage.REPOSITION, names, "").values()) == {Mode.PASSIVE}
    assert set(stage_modes(Strategy.FORCE, Stage.PULL, names, "").values()) == {Mode.TORQUE}
    assert set(stage_modes(Strategy.POSITION, Stage.PULL, names, "").values()) == {Mode.POSITION}
    multimode = stage_modes(Strategy.MULTIMODE, Stage.PULL, names, "shoulder")
    assert multimode.pop("shoulder") is Mode.POSITION
    assert set(multimode.values()) == {Mode.PASSIVE}
    for strategy in Strategy:
        compliant = stage_modes(strategy, Stage.GRASP, names, "shoulder", compliant_grasp=True)
        assert set(compliant.values()) == {Mode.TORQUE}


@pytest.mark.parametrize("stiffness", [150.0, 0.0])
def test_the_gripper_closes_on_a_compliant_arm_after_it_settles(
    arm: ArmModel, stiffness: float
) -> None:
    """Issue 23: in the grasp stage every joint is in TORQUE with gravity and a joint impedance
    about the grasp pose, and the grasp is requested grasp_settle_time after they are; with a
    stiffness of 0 the grasp is in POSITION, as before."""
    config = DoorTaskConfig(grasp_stiffness=stiffness)
    goal = DoorGoal(knob_pose=knob_pose(), pull_force=40.0, strategy=Strategy.FORCE)
    task = DoorTask(arm, goal, config)
    plant = KinematicDoorPlant(arm, task)
    seen: dict[str, object] = {}

    def hook(now, task, plant):
        wanted = Mode.TORQUE if stiffness else Mode.POSITION
        in_modes = all(m is wanted for m in plant.modes.values())
        if task.stage is Stage.GRASP and in_modes and "grasp_modes_at" not in seen:
            seen["grasp_modes_at"] = now
        if "grasp_requested_at" not in seen and any(
            isinstance(r, GraspRequest) for r in plant.requests
        ):
            seen["grasp_requested_at"] = now
            seen["modes"] = set(plant.modes.values())

    run(task, plant, hook=hook)
    assert task.result is not None and task.result.success, task.result
    if stiffness:
        assert seen["modes"] == {Mode.TORQUE}
        waited = seen["grasp_requested_at"] - seen["grasp_modes_at"]
        assert waited >= config.grasp_settle_time - 2 * DT
    else:
        assert seen["modes"] == {Mode.POSITION}


def test_the_compliant_grasp_commands_gravity_and_an_impedance_about_the_grasp_pose(
    arm: ArmModel,
) -> None:
    """The grasp stage's TORQUE command: the gravity as the feed-forward, and K (q* - q) -
    D qdot about the grasp pose q* as the setpoint."""
    config = DoorTaskConfig()
    goal = DoorGoal(knob_pose=knob_pose(), pull_force=40.0, strategy=Strategy.FORCE)
    task = DoorTask(arm, goal, config)
    plant = KinematicDoorPlant(arm, task)
    out = None
    now = 0.0
    while task.stage is not Stage.GRASP or set(plant.modes.values()) != {Mode.TORQUE}:
        out = task.step(now, plant.readings(now))
        plant.apply(now, out)
        now += DT
    target = plant.q.copy()
    plant.q = target + 0.01  # the arm sags 10 mrad off the grasp pose in every joint
    out = task.step(now, plant.readings(now))
    gravity = arm.evaluate(plant.q).gravity
    for i, name in enumerate(arm.joint_names):
        command = out.commands[name]
        assert command.mode is Mode.TORQUE
        assert command.feedforward == pytest.approx(gravity[i])
        assert command.setpoint == pytest.approx(-config.grasp_stiffness * 0.01, abs=0.05)


# ------------------------------------------------------------------ door angle, cart moves
@settings(max_examples=60, deadline=None)
@given(
    radius=st.floats(0.3, 1.5),
    angle=st.floats(0.0, 1.4),
    sense=st.sampled_from([1, -1]),
    heading=st.floats(-math.pi, math.pi),
    pitch=st.floats(-0.5, 0.5),
)
def test_door_angle_from_the_tool_pose_alone(
    radius: float, angle: float, sense: int, heading: float, pitch: float
) -> None:
    """Any radius, any pivot, any grasp orientation: the estimate is the door's rotation."""
    R0 = rz(heading) @ np.array(
        [[1, 0, 0], [0, math.cos(pitch), -math.sin(pitch)], [0, math.sin(pitch), math.cos(pitch)]]
    )
    estimator = DoorAngleEstimator()
    estimator.reference(R0, 0.0)
    for k in range(1, 11):
        estimate = estimator.update(rz(sense * angle * k / 10) @ R0)
    assert estimate == pytest.approx(angle, abs=1e-9)
    if angle > math.radians(1.0):
        assert estimator.opening_sign == sense
    del radius  # the estimate has no radius to use: that is the point


def test_a_sense_latched_from_a_transient_flips_when_the_door_reads_below_closed() -> None:
    """A jolt turns the tool 1.5 deg the wrong way first; then the door opens to 20 deg."""
    estimator = DoorAngleEstimator()
    estimator.reference(np.eye(3), 0.0)  # at the grasp
    estimator.update(rz(math.radians(1.5)))  # latches +1 from the jolt
    estimator.reference(rz(math.radians(1.5)))  # the pull begins (the task re-references)
    assert estimator.opening_sign == 1
    for deg in np.linspace(1.5, -20.0, 44):  # the door opens in the negative sense
        estimate = estimator.update(rz(math.radians(deg)))
        assert estimate >= -math.radians(2.0) - 1e-12
    assert estimator.opening_sign == -1
    assert estimate == pytest.approx(math.radians(20.0))


def test_the_sense_does_not_flip_once_set_by_the_goal_or_after_a_repositioning() -> None:
    given = DoorAngleEstimator(opening_sign=1)
    given.reference(np.eye(3), 0.0)
    assert given.update(rz(-0.2)) == pytest.approx(-0.2)  # configured: reported as it reads
    latched = DoorAngleEstimator()
    latched.reference(np.eye(3), 0.0)
    assert latched.update(rz(0.3)) == pytest.approx(0.3)
    latched.rebase(0.0)  # a repositioning settled it
    assert latched.update(rz(-0.1)) == pytest.approx(-0.1)
    assert latched.opening_sign == 1


def test_door_angle_is_held_across_a_re_reference() -> None:
    estimator = DoorAngleEstimator(opening_sign=-1)
    estimator.reference(np.eye(3), 0.0)
    assert estimator.update(rz(-0.2)) == pytest.approx(0.2)
    # The cart turns by 0.1 rad while the door stands still: re-reference, then continue.
    estimator.reference(rz(-0.2 - 0.1))
    assert estimator.update(rz(-0.2 - 0.1 - 0.05)) == pytest.approx(0.25)


def test_door_angle_counts_a_door_that_moves_while_the_cart_turns() -> None:
    estimator = DoorAngleEstimator(opening_sign=-1)
    estimator.reference(np.eye(3), 0.0)
    assert estimator.update(rz(-0.2)) == pytest.approx(0.2)
    # The cart turns by 0.1 rad and the door by 0.1 more meanwhile: the tool, seen from the
    # turned base, reads Rz(-(0.1 + 0.3)).
    estimator.rebase(0.1)
    assert estimator.update(rz(-0.4)) == pytest.approx(0.3)
    # and without the door moving, the cart's turn alone changes nothing
    estimator.rebase(-0.05)
    assert estimator.update(rz(-0.35)) == pytest.approx(0.3)


@settings(max_examples=40, deadline=None)
@given(x=st.floats(-1, 1), y=st.floats(-1, 1), yaw=st.floats(-1, 1), door=st.floats(0, 0.6))
def test_cart_move_restores_the_grasp_posture(x: float, y: float, yaw: float, door: float) -> None:
    grasp = knob_pose()
    grasp[:3, :3] = rz(yaw)
    grasp[:3, 3] += [x, y, 0.0]
    pivot = np.array([x - 0.8, y + 0.3, 0.0])
    turn = np.eye(4)
    turn[:3, :3] = rz(-door)
    turn[:3, 3] = pivot - turn[:3, :3] @ pivot
    now = turn @ grasp
    dx, dy, dyaw = cart_move_to_restore(grasp, now)
    move = np.eye(4)
    move[:3, :3] = rz(dyaw)
    move[:3, 3] = [dx, dy, 0.0]
    np.testing.assert_allclose(np.linalg.inv(move) @ now, grasp, atol=1e-9)


# ------------------------------------------------------------------------- end to end
@pytest.mark.parametrize("radius", [0.6, 0.8, 1.0])
def test_force_strategy_opens_doors_of_any_radius(arm: ArmModel, radius: float) -> None:
    goal = DoorGoal(knob_pose=knob_pose(), pull_force=40.0, strategy=Strategy.FORCE)
    task = DoorTask(arm, goal)  # the same configuration for every radius
    plant = KinematicDoorPlant(arm, task, radius=radius)
    stages = run(task, plant)
    assert task.result is not None and task.result.success, task.result
    assert stages[:3] == [Stage.APPROACH, Stage.GRASP, Stage.PULL]
    assert stages[-3:] == [Stage.PULL, Stage.RELEASE, Stage.DONE]
    middle = stages[3:-2]
    repositions = middle.count(Stage.REPOSITION)
    assert repositions >= 1  # 30 deg is more than the wrist's +-30 deg yaw allows at once
    assert middle == [Stage.REPOSITION, Stage.PULL] * repositions
    assert goal.target_angle <= plant.door < goal.target_angle + math.radians(2)
    assert task.result.angle_reached == pytest.approx(plant.door, abs=math.radians(0.2))
    errors = [abs(true - est) for stage, true, est in plant.history if stage is Stage.PULL]
    assert max(errors) < math.radians(0.5)
    assert np.all(plant.q >= arm.lower_limits - 1e-9)
    assert np.all(plant.q <= arm.upper_limits + 1e-9)
    # One request per actual mode change: into each pull, each reposition and the release.
    mode_requests = [r for r in plant.requests if isinstance(r, ModeRequest)]
    assert len(mode_requests) == (2 + 2 * repositions) * arm.dof


def test_a_cart_turn_that_ends_after_the_reply_does_not_offset_the_estimate(
    arm: ArmModel,
) -> None:
    """The cart's reply can come while the base still turns (its odometry ends the move, the
    commands reach the base with DDS latency). The estimate taken then is off by what is left;
    the next pull must not carry that offset on, or it stops short of the target."""
    goal = DoorGoal(knob_pose=knob_pose(), pull_force=40.0, strategy=Strategy.FORCE)
    task = DoorTask(arm, goal)
    lag = math.radians(1.5)
    plant = KinematicDoorPlant(arm, task, radius=0.8, cart_lag=lag)
    run(task, plant)
    assert task.result is not None and task.result.success, task.result
    assert any(isinstance(r, CartMoveRequest) for r in plant.requests)
    # the lag alone would leave the estimate 1.5 deg high per move, and the door short
    assert task.result.angle_reached == pytest.approx(plant.door, abs=math.radians(0.2))
    assert goal.target_angle <= plant.door < goal.target_angle + math.radians(2)


@pytest.mark.parametrize("odometry", [True, False])
def test_a_cart_that_turns_more_than_commanded_is_counted_by_its_odometry(
    arm: ArmModel, odometry: bool
) -> None:
    """A stall lengthens the cart's timed turn (in the demo the door ended at 24-36 deg for an
    estimate of 30): the turn the base's odometry measured is what the estimate counts. Without
    odometry the commanded turn is counted and the estimate is off by the difference."""
    goal = DoorGoal(knob_pose=knob_pose(), pull_force=40.0, strategy=Strategy.FORCE)
    task = DoorTask(arm, goal)
    plant = KinematicDoorPlant(arm, task, radius=0.8, cart_turn_error=0.3, odometry=odometry)
    run(task, plant)
    assert any(isinstance(r, CartMoveRequest) for r in plant.requests)
    assert task.result is not None
    errors = [abs(true - est) for stage, true, est in plant.history if stage is Stage.PULL]
    if odometry:
        assert task.result.success, task.result
        assert max(errors) < math.radians(0.5)
        assert task.result.angle_reached == pytest.approx(plant.door, abs=math.radians(0.2))
    else:
        assert max(errors) > math.radians(1.0)


def test_a_joint_near_a_limit_but_moving_away_triggers_no_repositioning(
    thesis_urdf: str,
) -> None:
    """The early repositioning counts a joint near a limit only once it comes closer.

    Here the wrist pitch starts each pull 23.4 deg from its limit and moves away from it as
    the door opens (to 28.6 deg at 13 deg of door); with a 27 deg margin it is "near" its limit
    at the start of every pull. A repositioning restores the grasp-time posture, so counting it
    repositioned after every degree of door (27 times to 30 deg). The yaw's limits are opened
    to 90 deg so that only the pitch is near one.
    """
    yaw_limits = 'lower="-0.5235987756" upper="0.5235987756"'
    start = thesis_urdf.index('<joint name="wrist_yaw"')
    at = thesis_urdf.index(yaw_limits, start)
    urdf = thesis_urdf[:at] + 'lower="-1.5707963268" upper="1.5707963268"'
    urdf += thesis_urdf[at + len(yaw_limits) :]
    arm = ArmModel(urdf)
    goal = DoorGoal(knob_pose=knob_pose(), pull_force=40.0, strategy=Strategy.FORCE)
    config = DoorTaskConfig(limit_margin=math.radians(27.0))
    task = DoorTask(arm, goal, config)
    plant = KinematicDoorPlant(arm, task)
    pitch = arm.joint_index("wrist_pitch")
    rooms: list[float] = []  # the pitch's room to its nearer limit at each pull cycle
    doors: list[float] = [0.0]  # the door angle at the start of each repositioning, rad
    last = [task.stage]  # the stage of the previous cycle

    def watch(now: float, task: DoorTask, plant: KinematicDoorPlant) -> None:
        if task.stage is Stage.PULL:
            q = plant.q[pitch]
            rooms.append(min(q - arm.lower_limits[pitch], arm.upper_limits[pitch] - q))
        elif task.stage is Stage.REPOSITION and last[0] is not Stage.REPOSITION:
            doors.append(plant.door)
        last[0] = task.stage

    run(task, plant, hook=watch)
    assert task.result is not None and task.result.success, task.result
    assert min(rooms) < config.limit_margin  # the pitch was near its limit
    # Repositionings: the scheduled one at 15 deg and one more when the shoulder, coming
    # closer to its limit, reaches the margin; never one after a degree of door.
    assert 2 <= len(doors) <= 3
    assert min(np.diff(doors)) > math.radians(5.0)


def test_force_strategy_commands_the_pull_wrench_and_gravity(arm: ArmModel) -> None:
    """In steady pulling every module is in TORQUE with setpoint J_b^T F_b (the plant's joints
    do not move, so no damping) and feed-forward g(q), F_b = [0, -F, 0, 0, 0, 0]."""
    goal = DoorGoal(knob_pose=knob_pose(), pull_force=40.0, strategy=Strategy.FORCE)
    task = DoorTask(arm, goal)
    plant = KinematicDoorPlant(arm, task)
    checked = 0
    now = 0.0
    while now < 60.0 and task.result is None:
        readings = plant.readings(now)
        out = task.step(now, readings)
        in_torque = all(m is Mode.TORQUE for m in out.feedback.joint_modes)
        ramped = np.allclose(out.feedback.wrench_command, [0, -40.0, 0, 0, 0, 0])
        if out.feedback.stage is Stage.PULL and in_torque and ramped:
            q = np.array([readings[n].position for n in arm.joint_names])
            expected = arm.body_jacobian(q).T @ np.array([0, -40.0, 0, 0, 0, 0])
            setpoints = np.array([out.commands[n].setpoint for n in arm.joint_names])
            feedforward = np.array([out.commands[n].feedforward for n in arm.joint_names])
            np.testing.assert_allclose(setpoints, expected, atol=1e-9)
            np.testing.assert_allclose(feedforward, arm.gravity(q), atol=1e-9)
            checked += 1
        plant.apply(now, out)
        now += DT
    assert task.result is not None and task.result.success
    assert checked > 5


def test_force_strategy_with_pull_speed_pulls_with_what_the_door_needs(arm: ArmModel) -> None:
    """task.pull_speed: the pull settles where the door moves the knob at that speed, far
    below the goal's 40 N. The plant's door turns at 0.05 rad/s per N·m above its 18 N·m, so
    0.05 m/s at the 0.8 m knob takes 24.06 N at the knob; the command carries the joint
    damping's share on top (the plant now reports joint rates, so D q_dot is in the law)."""
    goal = DoorGoal(knob_pose=knob_pose(), pull_force=40.0, strategy=Strategy.FORCE)
    # The kinematic plant has no mass: the door's speed follows the pull at once, so the
    # graph's gains (tuned against the door's and the arm's inertia) would ring at 50 Hz here.
    config = DoorTaskConfig(pull_speed=0.05, pull_speed_kp=5.0, pull_speed_ki=50.0)
    task = DoorTask(arm, goal, config)
    plant = KinematicDoorPlant(arm, task, report_velocity=True)
    trace: list[tuple[float, float, float]] = []  # (time, pull N, door rad) while pulling
    ends: list[tuple[float, float]] = []  # (pull N, knob speed m/s over its last 0.5 s)
    now = 0.0
    while now < 120.0 and task.result is None:
        out = task.step(now, plant.readings(now))
        plant.apply(now, out)
        if out.feedback.stage is Stage.PULL:
            trace.append((now, -float(out.feedback.wrench_command[1]), plant.door))
        elif trace and trace[-1][1] > 0.0:
            last = [row for row in trace if row[0] >= trace[-1][0] - 0.5]
            speed = 0.8 * (last[-1][2] - last[0][2]) / (last[-1][0] - last[0][0])
            ends.append((trace[-1][1], speed))
            trace.append((now, 0.0, plant.door))
        now += DT
    assert task.result is not None and task.result.success, task.result
    assert max(row[1] for row in trace) <= 40.0 + 1e-9
    assert len(ends) >= 2  # a pull, a repositioning, another pull
    # what the plant's door needs at 0.05 m/s of the knob: 24.06 N
    need = (plant.friction + 0.05 / (plant.radius * plant.RATE_PER_NM)) / plant.radius
    for settled, speed in ends[:-1]:  # the last pull ends at the target, maybe unsettled
        assert speed == pytest.approx(0.05, rel=0.1)  # the knob at the pull speed
        assert need <= settled <= 1.1 * need  # what the door needs, plus the damping's share


@pytest.mark.parametrize("pull_speed", [0.05, 0.0], ids=["regulated", "constant"])
def test_a_door_that_needs_more_than_the_ceiling_aborts_naming_it(
    arm: ArmModel, pull_speed: float
) -> None:
    """Issue 25: the goal's pull_force is the ceiling. The plant's door needs 18 N·m / 0.8 m =
    22.5 N; with 20 N allowed it never moves, and the task says so within ceiling_time of
    reaching the ceiling (not after the 15 s stall timeout). With 30 N the same door opens."""
    config = DoorTaskConfig(pull_speed=pull_speed, pull_speed_kp=5.0, pull_speed_ki=50.0)
    for ceiling, opens in ((20.0, False), (30.0, True)):
        goal = DoorGoal(knob_pose=knob_pose(), pull_force=ceiling, strategy=Strategy.FORCE)
        task = DoorTask(arm, goal, config)
        plant = KinematicDoorPlant(arm, task, report_velocity=True)
        pulling = []

        def hook(now, task, plant, pulling=pulling):
            if task.stage is Stage.PULL:
                pulling.append(now)

        run(task, plant, hook=hook)
        assert task.result is not None
        assert task.result.success is opens, task.result.message
        if not opens:
            assert "pull ceiling" in task.result.message
            assert "20.0 N" in task.result.message
            assert plant.door < 1e-6
            # the regulator climbs to the ceiling first (50 N/(m/s)/s at 0.05 m/s: 8 s)
            assert pulling[-1] - pulling[0] < config.ceiling_time + 9.0
            assert pulling[-1] - pulling[0] < config.stall_timeout


def _true_tangent(plant: KinematicDoorPlant) -> np.ndarray:
    """The knob's direction of opening in ``mrr_base``: -y of the knob frame (horizontal)."""
    return plant.knob_in_base(plant.door)[:3, :3] @ np.array([0.0, -1.0, 0.0])


@pytest.mark.parametrize("radius", [0.6, 1.0])
def test_adaptive_strategy_learns_the_tangent_from_the_motion_and_opens_the_door(
    arm: ArmModel, radius: float
) -> None:
    """Issue 25's baseline: the tangent estimate starts 20 deg off (set at the first pull
    cycle), turns onto the knob's true tangent from the tool's velocity alone, follows it as
    the door turns and across the repositionings (the base moves), and the door opens. The
    plant's door moves with the force along its true tangent, so an estimate that stayed off
    would pull with cos(20 deg) of the force and push the rest into the hinge."""
    goal = DoorGoal(knob_pose=knob_pose(), pull_force=40.0, strategy=Strategy.ADAPTIVE)
    config = DoorTaskConfig(pull_speed=0.05, pull_speed_kp=5.0, pull_speed_ki=50.0)
    task = DoorTask(arm, goal, config)
    plant = KinematicDoorPlant(arm, task, radius=radius, report_velocity=True, report_torque=True)
    strategy = task._strategy
    assert isinstance(strategy, AdaptivePull)
    errors: list[tuple[float, float]] = []  # (time, estimate's error to the true tangent, rad)
    moving: list[float] = []  # when the door began to move

    def hook(now, task, plant):
        if task.stage is not Stage.PULL or strategy._last_cycle != now:
            return  # the estimate is the strategy's only in the cycles it commands
        if not errors:
            strategy.tangent = rz(math.radians(20.0))[:3, :3] @ strategy.tangent
        if not moving and plant.door > math.radians(0.2):
            moving.append(now)
        true = _true_tangent(plant)
        errors.append((now, math.acos(min(1.0, float(strategy.tangent @ true)))))

    stages = run(task, plant, hook=hook)
    assert task.result is not None and task.result.success, task.result
    assert Stage.REPOSITION in stages
    assert plant.door >= goal.target_angle
    assert errors[0][1] == pytest.approx(math.radians(20.0), abs=math.radians(1.0))
    # learnt within 2 s of the door moving, then kept within 1.5 deg, repositionings included
    # (the estimate lags a turning door by its rate over gamma |v|^2, 0.6 deg here, and by
    # the velocity filter's 50 ms)
    late = [e for t, e in errors if t > moving[0] + 2.0]
    assert late and max(late) < math.radians(1.5), math.degrees(max(late))


def test_multimode_strategy_one_active_joint(arm: ArmModel) -> None:
    goal = DoorGoal(knob_pose=knob_pose(), strategy=Strategy.MULTIMODE)
    task = DoorTask(arm, goal)
    plant = KinematicDoorPlant(arm, task)
    modes_in_pull = set()

    def hook(now, task, plant):
        if task.stage is Stage.PULL:
            modes_in_pull.add(tuple(plant.modes[n] for n in arm.joint_names))

    run(task, plant, hook=hook)
    assert task.result is not None and task.result.success, task.result
    assert task.active_joint == "shoulder"
    expected = tuple(Mode.POSITION if n == "shoulder" else Mode.PASSIVE for n in arm.joint_names)
    assert expected in modes_in_pull
    assert plant.door >= goal.target_angle


def test_position_baseline_needs_the_right_radius(arm: ArmModel) -> None:
    mismatch = {}
    for estimate in (0.8, 0.88):
        goal = DoorGoal(knob_pose=knob_pose(), strategy=Strategy.POSITION, radius_estimate=estimate)
        task = DoorTask(arm, goal)
        plant = KinematicDoorPlant(arm, task, radius=0.8)
        run(task, plant)
        assert task.result is not None and task.result.success, task.result
        mismatch[estimate] = plant.mismatch
    assert mismatch[0.8] < 2e-3  # the arc it tracks is the door's
    assert mismatch[0.88] > 5 * max(mismatch[0.8], 1e-3)  # a 10 % error fights the door


# ---------------------------------------------------------------------------- aborts
def _inject(condition, action):
    def hook(now, task, plant):
        if condition(now, task, plant):
            action(now, task, plant)

    return hook


def test_module_fault_aborts_and_holds(arm: ArmModel) -> None:
    goal = DoorGoal(knob_pose=knob_pose(), pull_force=40.0, strategy=Strategy.FORCE)
    task = DoorTask(arm, goal)
    plant = KinematicDoorPlant(arm, task)
    hook = _inject(
        lambda now, t, p: t.stage is Stage.PULL and t.door_angle > math.radians(5),
        lambda now, t, p: p.faults.setdefault("elbow", 3),
    )
    stages = run(task, plant, hook=hook)
    assert stages[-1] is Stage.ABORTED
    result = task.result
    assert result is not None and not result.success
    assert result.failed_module == "elbow"
    assert "over torque" in result.message and "elbow" in result.message
    out = task.step(1e3, plant.readings(1e3))
    assert np.all(out.feedback.wrench_command == 0.0)
    for cmd in out.commands.values():
        assert cmd.mode in (Mode.POSITION, Mode.TORQUE)
        if cmd.mode is Mode.TORQUE:
            assert cmd.setpoint == 0.0  # stop pulling, carry gravity only, until in POSITION
    wanted = {r.joint for r in plant.requests[-arm.dof :] if isinstance(r, ModeRequest)}
    assert wanted == set(arm.joint_names)


def test_stale_state_aborts_naming_the_module(arm: ArmModel) -> None:
    goal = DoorGoal(knob_pose=knob_pose(), pull_force=40.0, strategy=Strategy.FORCE)
    task = DoorTask(arm, goal)
    plant = KinematicDoorPlant(arm, task)
    hook = _inject(
        lambda now, t, p: t.stage is Stage.PULL and "wrist_pitch" not in p.frozen_stamps,
        lambda now, t, p: p.frozen_stamps.__setitem__("wrist_pitch", now),
    )
    run(task, plant, hook=hook)
    assert task.result is not None and task.result.failed_module == "wrist_pitch"
    assert "stale" in task.result.message


def test_unreachable_knob_aborts_in_the_approach(arm: ArmModel) -> None:
    far = knob_pose()
    far[:3, 3] = [0.0, 2.5, 1.0]
    task = DoorTask(arm, DoorGoal(knob_pose=far))
    plant = KinematicDoorPlant(arm, task)
    stages = run(task, plant, max_time=1.0)
    assert stages == [Stage.APPROACH, Stage.ABORTED]
    assert "out of reach" in task.result.message


def test_refused_grasp_and_mode_timeout_abort(arm: ArmModel) -> None:
    task = DoorTask(arm, DoorGoal(knob_pose=knob_pose()))
    plant = KinematicDoorPlant(arm, task)
    plant.refuse_grasp = True
    assert run(task, plant)[-1] is Stage.ABORTED
    assert task.result.message.startswith("grasp failed")

    task = DoorTask(arm, DoorGoal(knob_pose=knob_pose()))
    plant = KinematicDoorPlant(arm, task)
    plant.ignore_modes = {"waist"}
    run(task, plant)
    assert task.result.failed_module == "waist"
    assert "did not switch to TORQUE" in task.result.message


def test_goal_validation(arm: ArmModel) -> None:
    with pytest.raises(ConfigError, match="radius_estimate"):
        DoorTask(arm, DoorGoal(knob_pose=knob_pose(), strategy=Strategy.POSITION))
    with pytest.raises(ConfigError, match="target_angle"):
        DoorTask(arm, DoorGoal(knob_pose=knob_pose(), target_angle=math.radians(100)))
    with pytest.raises(ConfigError, match="pull_force"):
        DoorTask(arm, DoorGoal(knob_pose=knob_pose(), pull_force=0.0))
    with pytest.raises(ConfigError, match="active_joint"):
        DoorTask(arm, DoorGoal(knob_pose=knob_pose(), active_joint="elbow"))
    with pytest.raises(ConfigError, match="hinge_side"):
        DoorTask(arm, DoorGoal(knob_pose=knob_pose()), DoorTaskConfig(hinge_side=0))
