"""Find executables through the ament index, the way ``ros2 run`` does.

``ros2 run <package> <executable>`` looks the package up in the ament index
(``share/ament_index/resource_index/packages``), takes its install prefix, and runs the file
``<prefix>/lib/<package>/<executable>``, which must be executable. This module does exactly that,
without needing ros2cli (not available as a wheel, see ENVIRONMENT.md).
"""

from __future__ import annotations

import os
from pathlib import Path

from ament_index_python.packages import (
    PackageNotFoundError,
    get_package_prefix,
    get_packages_with_prefixes,
)

from mrr_ros_common.exceptions import ExecutableNotFound, PackageNotFound


def list_packages() -> list[str]:
    """Names of the indexed packages that install executables (what ``run`` can start), sorted."""
    return sorted(
        name
        for name, prefix in get_packages_with_prefixes().items()
        if (Path(prefix) / "lib" / name).is_dir()
    )


def list_executables(package: str) -> list[str]:
    """Executables a package installs in ``lib/<package>``, sorted.

    Raises:
        PackageNotFound: the package is not in the ament index.
    """
    try:
        prefix = get_package_prefix(package)
    except (PackageNotFoundError, ValueError) as exc:
        raise PackageNotFound(package, list_packages()) from exc
    libdir = Path(prefix) / "lib" / package
    if not libdir.is_dir():
        return []
    return sorted(
        entry.name for entry in libdir.iterdir() if entry.is_file() and os.access(entry, os.X_OK)
    )


def resolve_executable(package: str, executable: str) -> str:
    """Absolute path of ``executable`` of ``package``, as ``ros2 run`` would run it.

    Raises:
        PackageNotFound: the package is not in the ament index.
        ExecutableNotFound: the package has no such executable.
    """
    available = list_executables(package)
    if executable not in available:
        raise ExecutableNotFound(package, executable, available)
    return str(Path(get_package_prefix(package)) / "lib" / package / executable)
