"""Errors of starting ROS executables. Each carries a message meant for the user."""


class LaunchError(Exception):
    """Base class: an executable could not be found or started."""


class PackageNotFound(LaunchError):
    """An ament package is not in the index."""

    def __init__(self, package: str, available: list[str]) -> None:
        self.package = package
        self.available = available
        super().__init__(
            f"package '{package}' not found; available packages: {', '.join(available) or 'none'}"
        )


class ExecutableNotFound(LaunchError):
    """A package has no executable of that name."""

    def __init__(self, package: str, executable: str, available: list[str]) -> None:
        self.package = package
        self.executable = executable
        self.available = available
        super().__init__(
            f"package '{package}' has no executable '{executable}'; "
            f"available: {', '.join(available) or 'none'}"
        )
