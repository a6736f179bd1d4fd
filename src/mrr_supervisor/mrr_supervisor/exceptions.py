"""Errors of the supervisor core. Each carries the data needed to explain itself."""

from __future__ import annotations

from collections.abc import Sequence


class SupervisorError(Exception):
    """Base class of every error of :mod:`mrr_supervisor`."""


class ModelError(SupervisorError):
    """The robot description cannot be turned into an arm model."""


class FrameNotFound(ModelError):
    """A frame the supervisor needs is not in the robot description."""

    def __init__(self, name: str, available: Sequence[str]) -> None:
        self.name = name
        self.available = list(available)
        super().__init__(
            f"frame '{name}' is not in the robot description; frames: {', '.join(self.available)}"
        )


class JointNotFound(ModelError):
    """A joint name is not one of the arm's joints."""

    def __init__(self, name: str, available: Sequence[str]) -> None:
        self.name = name
        self.available = list(available)
        super().__init__(f"joint '{name}' is not an arm joint; arm joints: {', '.join(available)}")


class UnsupportedJoint(ModelError):
    """A joint of the chain is of a type the supervisor cannot command."""

    def __init__(self, name: str, kind: str) -> None:
        self.name = name
        self.kind = kind
        super().__init__(
            f"joint '{name}' is of type '{kind}'; the arm chain may hold only revolute, "
            "continuous and prismatic joints"
        )


class DimensionError(SupervisorError):
    """An array has the wrong length for the arm."""

    def __init__(self, what: str, expected: int, got: int) -> None:
        self.what = what
        self.expected = expected
        self.got = got
        super().__init__(f"{what} has {got} entries; the arm has {expected} joints")


class ConfigError(SupervisorError):
    """A configuration value or goal field is out of its allowed range."""


class IllegalTransition(SupervisorError):
    """The door task was asked to go from one stage to a stage it cannot reach from there."""

    def __init__(self, source: str, target: str, allowed: Sequence[str]) -> None:
        self.source = source
        self.target = target
        self.allowed = list(allowed)
        super().__init__(
            f"illegal stage transition {source} -> {target}; from {source} the task may go to: "
            f"{', '.join(self.allowed) or 'nothing (terminal stage)'}"
        )


class UnknownStrategy(ConfigError):
    """A pull strategy name that no strategy is registered as."""

    def __init__(self, name: str, known: Sequence[str]) -> None:
        self.name = name
        self.known = sorted(known)
        super().__init__(f"unknown strategy '{name}'; one of {', '.join(self.known)}")


class PullAborted(SupervisorError):
    """A pull strategy cannot go on pulling; the door task aborts with this reason.

    Args:
        reason: why, for the result's message.
        failed_module: the joint (module) at fault, "" when none.
    """

    def __init__(self, reason: str, failed_module: str = "") -> None:
        super().__init__(reason)
        self.reason = reason
        self.failed_module = failed_module
