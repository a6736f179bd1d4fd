"""Errors of the mrr tool. Each carries a message meant for the user, shown without a traceback."""

from mrr_ros_common.exceptions import ExecutableNotFound, LaunchError, PackageNotFound

__all__ = ["USER_ERRORS", "ExecutableNotFound", "LaunchError", "MrrError", "PackageNotFound"]


class MrrError(Exception):
    """Base class: a user-facing error of an ``mrr`` command."""


#: Errors below bring-up that an ``mrr`` command shows as its own, without a traceback.
USER_ERRORS: tuple[type[Exception], ...] = (MrrError, LaunchError)
