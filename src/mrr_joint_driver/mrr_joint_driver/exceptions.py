"""Errors of the joint driver. Each carries a message meant for the operator."""


class DriverError(Exception):
    """Base class of the joint driver's errors."""


class UnknownStrategy(DriverError):
    """A passive-mode compensation strategy that does not exist."""

    def __init__(self, name: str, known: tuple[str, ...]) -> None:
        self.name = name
        self.known = known
        super().__init__(
            f"unknown passive compensation strategy '{name}'; known strategies: {', '.join(known)}"
        )


class ConfigError(DriverError):
    """A driver parameter that is invalid; names the parameter and the accepted values."""

    def __init__(self, parameter: str, value: object, expected: str) -> None:
        self.parameter = parameter
        self.value = value
        super().__init__(f"parameter '{parameter}' = {value!r}: expected {expected}")
