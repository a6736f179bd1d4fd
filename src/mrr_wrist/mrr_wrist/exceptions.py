"""Exceptions of the ``mrr_wrist`` package.

Every error carries the data that explains it, so a node can put a useful message in a
service response or in /diagnostics without parsing strings.
"""

from __future__ import annotations

import math


class WristError(Exception):
    """Base class of every error raised by ``mrr_wrist``."""


class InvalidPhi(WristError):
    """The inclination angle of the oblique joint is outside (0, pi/4).

    (4-12) gives |beta| <= 2 phi and the pitch/yaw relations (4-15), (4-26) need
    |beta| < pi/2, so only 0 < phi < pi/4 describes a usable DAUJ.
    """

    def __init__(self, phi: float) -> None:
        self.phi = phi
        super().__init__(
            f"inclination angle phi = {phi!r} rad ({math.degrees(phi):.3f} deg) is outside "
            "(0, 45 deg): the DAUJ relations (4-12)..(4-26) need 0 < phi < pi/4"
        )


class OutOfWorkspace(WristError):
    """A pitch/yaw pair is outside the wrist's workspace.

    Attributes:
        pitch: requested pitch delta, rad.
        yaw: requested yaw gamma, rad.
        reason: which bound is violated, in words.
    """

    def __init__(self, pitch: float, yaw: float, reason: str) -> None:
        self.pitch = pitch
        self.yaw = yaw
        self.reason = reason
        super().__init__(
            f"pitch {math.degrees(pitch):.3f} deg, yaw {math.degrees(yaw):.3f} deg is outside "
            f"the wrist workspace: {reason}"
        )


class UnsupportedMode(WristError):
    """A working-mode request the wrist cannot honour (unknown mode or passive strategy)."""

    def __init__(self, mode: int, reason: str) -> None:
        self.mode = mode
        self.reason = reason
        super().__init__(f"wrist cannot switch to mode {mode}: {reason}")


class MotorStateUnavailable(WristError):
    """A wrist motor's state is missing or stale, so the wrist state cannot be computed."""

    def __init__(self, motor: str, age: float | None, timeout: float) -> None:
        self.motor = motor
        self.age = age
        self.timeout = timeout
        detail = "no state received yet" if age is None else f"last state {age:.3f} s old"
        super().__init__(f"motor {motor}: {detail} (timeout {timeout:.3f} s)")
