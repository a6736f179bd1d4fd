"""Errors of the robot description. Each message says what is wrong and what would be right."""

from __future__ import annotations


class DescriptionError(Exception):
    """Base class of every error of :mod:`mrr_description`."""


class UnknownAssembly(DescriptionError):
    """No assembly file of that name exists."""

    def __init__(self, name: str, available: list[str]) -> None:
        self.name = name
        self.available = available
        super().__init__(
            f"unknown assembly '{name}'; available assemblies: {', '.join(available) or 'none'}"
        )


class AssemblyError(DescriptionError):
    """An assembly file is malformed (missing key, unknown module type, duplicate name...)."""

    def __init__(self, source: str, problem: str) -> None:
        self.source = source
        self.problem = problem
        super().__init__(f"{source}: {problem}")


class UnknownJoint(DescriptionError):
    """A joint or CAN module name is not part of the assembly."""

    def __init__(self, kind: str, name: str, available: list[str]) -> None:
        self.kind = kind
        self.name = name
        self.available = available
        super().__init__(f"no {kind} '{name}' in this assembly; available: {', '.join(available)}")
