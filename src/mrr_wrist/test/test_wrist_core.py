"""Tests of the wrist node's pure logic (mrr_wrist.wrist_core)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mrr_wrist.exceptions import OutOfWorkspace, UnsupportedMode

from mrr_wrist import dauj
from mrr_wrist import wrist_core as core

PHI = dauj.DEFAULT_PHI


def _motors(
    yaw: float,
    pitch: float,
    *,
    rates: tuple[float, float] = (0.0, 0.0),
    torques: tuple[float, float] = (0.0, 0.0),
    mode: int = core.Mode.TORQUE,
    turns: tuple[int, int] = (0, 0),
) -> tuple[core.MotorSample, core.MotorSample]:
    p, y = dauj.arm_joints_to_dauj(yaw, pitch)
    theta1, theta3 = dauj.inverse(p, y, PHI)
    theta1 += 2 * math.pi * turns[0]
    theta3 += 2 * math.pi * turns[1]
    theta1, theta3 = dauj.motor_to_module_angles(theta1, theta3)  # what the modules report
    return (
        core.MotorSample(theta1, rates[0], 0.0, torques[0], theta1, mode),
        core.MotorSample(theta3, rates[1], 0.0, torques[1], theta3, mode),
    )


def _theta(m1: core.MotorSample, m3: core.MotorSample) -> tuple[float, float]:
    """Thesis motor angles of two module samples."""
    return dauj.module_to_motor_angles(m1.position, m3.position)


def test_module_zero_is_the_straight_wrist() -> None:
    assert dauj.forward(*dauj.module_to_motor_angles(0.0, 0.0), PHI) == pytest.approx(
        (0.0, 0.0), abs=1e-15
    )
    m1, m3 = _motors(0.0, 0.0)
    assert (m1.position, m3.position) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_joint_state_positions_velocities_and_torques() -> None:
    rng = np.random.default_rng(3)
    for yaw, pitch in rng.uniform(-0.5, 0.5, size=(50, 2)):
        if math.hypot(yaw, pitch) < 0.1:
            continue
        m1, m3 = _motors(yaw, pitch, turns=(1, -2))
        tau_joint = rng.normal(0.0, 3.0, size=2)
        tau_p, tau_y = dauj.arm_joints_to_dauj(*tau_joint)
        tau1, tau3 = dauj.motor_torques(*_theta(m1, m3), tau_p, tau_y, PHI)
        rates = rng.normal(0.0, 1.0, size=2)
        m1 = core.MotorSample(m1.position, rates[0], 0.0, tau1, 0.0, core.Mode.TORQUE)
        m3 = core.MotorSample(m3.position, rates[1], 0.0, tau3, 0.0, core.Mode.TORQUE)
        state = core.joint_state(m1, m3, PHI)
        assert state.position == pytest.approx((yaw, pitch), abs=1e-9)
        assert state.torque == pytest.approx(tuple(tau_joint), abs=1e-9)
        assert state.torque_reliable
        # Rates against a finite difference of the positions along the motor rates.
        h = 1e-6
        ahead = core.joint_state(
            core.MotorSample(m1.position + h * rates[0], 0, 0, 0, 0, core.Mode.TORQUE),
            core.MotorSample(m3.position + h * rates[1], 0, 0, 0, 0, core.Mode.TORQUE),
            PHI,
        )
        behind = core.joint_state(
            core.MotorSample(m1.position - h * rates[0], 0, 0, 0, 0, core.Mode.TORQUE),
            core.MotorSample(m3.position - h * rates[1], 0, 0, 0, 0, core.Mode.TORQUE),
            PHI,
        )
        fd = (np.array(ahead.position) - np.array(behind.position)) / (2 * h)
        np.testing.assert_allclose(state.velocity, fd, atol=1e-6)


def test_joint_state_torque_source_and_unreliable_near_straight_wrist() -> None:
    m1, m3 = _motors(0.001, -0.001, torques=(1.0, 1.0))
    state = core.joint_state(m1, m3, PHI)
    assert not state.torque_reliable
    assert all(math.isfinite(t) for t in state.torque)
    assert state.condition_number > dauj.RELIABLE_CONDITION
    sensed = core.MotorSample(m1.position, 0.0, 2.0, 0.0, 0.0, core.Mode.TORQUE)
    zero = core.MotorSample(m3.position, 0.0, 0.0, 0.0, 0.0, core.Mode.TORQUE)
    assert core.joint_state(sensed, zero, PHI, torque_source="torque").torque != (0.0, 0.0)
    assert core.joint_state(sensed, zero, PHI).torque == (0.0, 0.0)
    with pytest.raises(ValueError, match="torque source"):
        core.joint_state(sensed, zero, PHI, torque_source="current")


def test_combined_mode() -> None:
    m1, m3 = _motors(0.2, 0.1, mode=core.Mode.POSITION)
    assert core.combined_mode(m1, m3) == (core.Mode.POSITION, "")
    passive = core.MotorSample(m3.position, 0, 0, 0, 0, core.Mode.PASSIVE)
    mode, message = core.combined_mode(m1, passive)
    assert mode == core.Mode.FAULT
    assert "wrist_m1 POSITION" in message and "wrist_m3 PASSIVE" in message
    faulted = core.MotorSample(0.0, 0, 0, 0, 0, core.Mode.FAULT, fault_code=7, fault_message="lost")
    assert core.combined_mode(faulted, m3) == (core.Mode.FAULT, "wrist_m1 in FAULT: lost")
    state = core.joint_state(faulted, m3, PHI)
    assert state.fault_code == 7 and state.mode == core.Mode.FAULT


def test_combined_mode_while_the_wrist_switches_its_motors() -> None:
    m1, m3 = _motors(0.2, 0.1, mode=core.Mode.POSITION)
    torque = core.MotorSample(m3.position, 0, 0, 0, 0, core.Mode.TORQUE)
    # m3 switched first: the wrist is still in POSITION until m1 follows, and not faulted
    mode, message = core.combined_mode(m1, torque, switching_to=core.Mode.TORQUE)
    assert mode == core.Mode.POSITION and "switching to TORQUE" in message
    mode, _ = core.combined_mode(torque, m3, switching_to=core.Mode.TORQUE)
    assert mode == core.Mode.POSITION
    state = core.joint_state(m1, torque, PHI, switching_to=core.Mode.TORQUE)
    assert state.mode == core.Mode.POSITION and state.fault_code == core.FAULT_NONE
    # a disagreement that is not the switch in flight is still a fault
    passive = core.MotorSample(m3.position, 0, 0, 0, 0, core.Mode.PASSIVE)
    assert core.combined_mode(m1, passive, switching_to=core.Mode.TORQUE)[0] == core.Mode.FAULT
    # a faulted motor wins over a switch
    faulted = core.MotorSample(0.0, 0, 0, 0, 0, core.Mode.FAULT, fault_code=7, fault_message="x")
    assert core.combined_mode(faulted, torque, switching_to=core.Mode.TORQUE)[0] == core.Mode.FAULT


def test_nearest_motor_solution_avoids_needless_turns() -> None:
    rng = np.random.default_rng(13)
    for _ in range(100):
        pitch, yaw = rng.uniform(-dauj.PITCH_YAW_LIMIT, dauj.PITCH_YAW_LIMIT, size=2)
        ref = rng.uniform(-30.0, 30.0, size=2)
        t1, t3 = core.nearest_motor_solution(pitch, yaw, ref[0], ref[1], PHI)
        assert dauj.forward(t1, t3, PHI) == pytest.approx((pitch, yaw), abs=1e-9)
        assert abs(t1 - ref[0]) <= math.pi + 1e-9
        assert abs(t3 - ref[1]) <= math.pi + 1e-9


def test_nearest_motor_solution_is_continuous_through_the_straight_wrist() -> None:
    """Straight through beta = 0 the wrist changes branch of (4-13); the motors must not jump."""
    theta = dauj.inverse(0.2, 0.0, PHI)
    worst = 0.0
    for pitch in np.linspace(0.2, -0.2, 401):
        new = core.nearest_motor_solution(pitch, 0.0, theta[0], theta[1], PHI)
        worst = max(worst, abs(new[0] - theta[0]), abs(new[1] - theta[1]))
        theta = new
    # 1 mrad output steps; dbeta/dtheta >= tan(phi)/(1 + tan^2 phi) > 0.3 on this path.
    assert worst < 0.01


def test_torque_command_round_trips_through_the_motors() -> None:
    m1, m3 = _motors(0.3, -0.2)
    command = core.JointCommand(setpoint=(2.0, -1.5), feedforward=(0.5, 0.25))
    plan = core.motor_commands(core.Mode.TORQUE, command, m1, m3, PHI)
    assert plan is not None
    (c1, c3) = plan.motors
    back = dauj.output_torques(*_theta(m1, m3), c1.setpoint, c3.setpoint, PHI)
    assert dauj.dauj_to_arm_joints(*back) == pytest.approx(command.setpoint, abs=1e-9)
    ff = dauj.output_torques(*_theta(m1, m3), c1.feedforward_torque, c3.feedforward_torque, PHI)
    assert dauj.dauj_to_arm_joints(*ff) == pytest.approx(command.feedforward, abs=1e-9)
    assert plan.joint_torque == pytest.approx((2.5, -1.25))


def test_position_command_maps_to_motor_angles_near_present_ones() -> None:
    m1, m3 = _motors(0.1, 0.1, mode=core.Mode.POSITION, turns=(3, -1))
    plan = core.motor_commands(
        core.Mode.POSITION, core.JointCommand(setpoint=(0.3, -0.4)), m1, m3, PHI
    )
    assert plan is not None
    t1, t3 = plan.motors[0].setpoint, plan.motors[1].setpoint
    pitch, yaw = dauj.forward(*dauj.module_to_motor_angles(t1, t3), PHI)
    assert dauj.dauj_to_arm_joints(pitch, yaw) == pytest.approx((0.3, -0.4), abs=1e-9)
    assert abs(t1 - m1.position) < math.pi and abs(t3 - m3.position) < math.pi
    with pytest.raises(OutOfWorkspace, match="yaw"):
        core.motor_commands(core.Mode.POSITION, core.JointCommand(setpoint=(0.7, 0.0)), m1, m3)


def test_passive_off_and_bad_commands() -> None:
    m1, m3 = _motors(0.2, 0.2, mode=core.Mode.PASSIVE)
    plan = core.motor_commands(
        core.Mode.PASSIVE, core.JointCommand(setpoint=(9.0, 9.0), feedforward=(1.0, 0.0)), m1, m3
    )
    assert plan is not None
    assert plan.motors[0].setpoint == 0.0 and plan.motors[1].setpoint == 0.0
    assert plan.motors[0].feedforward_torque != 0.0
    assert core.motor_commands(core.Mode.OFF, core.JointCommand((0.0, 0.0)), m1, m3) is None
    with pytest.raises(ValueError, match="non-finite"):
        core.motor_commands(core.Mode.TORQUE, core.JointCommand((math.nan, 0.0)), m1, m3)


def test_a_wrist_in_fault_holds_every_motor_still_driven() -> None:
    def motor(mode: int) -> core.MotorSample:
        return core.MotorSample(0.1, 0.0, 0.0, 1.0, 0.0, mode)

    torque, passive = motor(core.Mode.TORQUE), motor(core.Mode.PASSIVE)
    faulted, held = motor(core.Mode.FAULT), motor(core.Mode.POSITION)
    assert core.motors_to_hold((torque, faulted), (False, True)) == (0,)
    assert core.motors_to_hold((faulted, passive), (True, False)) == (1,)
    assert core.motors_to_hold((held, faulted), (False, True)) == ()
    assert core.motors_to_hold((torque, torque), (False, True)) == (0,)  # the other lost
    assert core.motors_to_hold((passive, held), (False, False)) == ()  # only disagreeing


def test_held_setpoint_after_a_mode_switch() -> None:
    m1, m3 = _motors(0.25, -0.1, mode=core.Mode.POSITION)
    assert core.held_setpoint(core.Mode.POSITION, m1, m3, PHI) == pytest.approx(
        (0.25, -0.1), abs=1e-9
    )
    assert core.held_setpoint(core.Mode.OFF, m1, m3, PHI) == (0.0, 0.0)


def test_validate_mode_request() -> None:
    assert core.validate_mode_request(3, "", 0) == (core.Mode.PASSIVE, "model")
    assert core.validate_mode_request(3, "model", 0) == (core.Mode.PASSIVE, "model")
    assert core.validate_mode_request(2, "trend", 1) == (core.Mode.TORQUE, "")
    with pytest.raises(UnsupportedMode, match="settable modes"):
        core.validate_mode_request(4, "", 0)
    with pytest.raises(UnsupportedMode, match="settable modes"):
        core.validate_mode_request(17, "", 0)
    with pytest.raises(UnsupportedMode, match="no joint torque sensor"):
        core.validate_mode_request(3, "torque_feedback", 0)
    # motors on their modules' torque loops: that strategy (or the default) and no other
    loop = "torque_loop"
    assert core.validate_mode_request(3, "", 0, loop) == (core.Mode.PASSIVE, loop)
    assert core.validate_mode_request(3, loop, 0, loop) == (core.Mode.PASSIVE, loop)
    with pytest.raises(UnsupportedMode, match="motor_passive_strategy"):
        core.validate_mode_request(3, "model", 0, loop)
    with pytest.raises(UnsupportedMode, match="trend"):
        core.validate_mode_request(3, "", -1)


def test_mode_change_success_and_rollback() -> None:
    change = core.ModeChange(core.Mode.PASSIVE, "model", (1, 1), ("", ""))
    ok = core.MotorModeResult("ok", "switched")
    refused = core.MotorModeResult("refused", "module in FAULT")
    both = change.conclude((ok, ok))
    assert both.success and both.rollback == ()
    one = change.conclude((ok, refused))
    assert not one.success and one.rollback == (0,)
    assert "wrist_m3 refused: module in FAULT" in one.message
    assert change.rollback_request(0) == (core.Mode.POSITION, "")
    text = change.describe_rollback(one, {0: ok})
    assert "wrist_m1 put back to POSITION" in text
    text = change.describe_rollback(one, {0: refused})
    assert "could NOT be put back" in text
    timeout = core.MotorModeResult("timeout", "no answer within 2 s")
    assert change.conclude((refused, timeout)).rollback == (1,)
    assert change.conclude((refused, refused)).rollback == ()


def test_rollback_restores_passive_strategy_and_replaces_homing() -> None:
    change = core.ModeChange(core.Mode.TORQUE, "", (3, 4), ("model", ""))
    assert change.rollback_request(0) == (core.Mode.PASSIVE, "model")
    assert change.rollback_request(1) == (core.Mode.POSITION, "")
