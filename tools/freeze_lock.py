#!/usr/bin/env python3
"""Write requirements/lock.txt from the current venv: every installed wheel, exactly pinned.

Run with the venv's python (``.venv/bin/python tools/freeze_lock.py``) after changing what is
installed. ``pip freeze`` is not usable as is: the ROS wheels carry ``*.egg-info`` metadata of
the ROS packages inside them (e.g. ``action_msgs`` inside ``ros-action-msgs``), which pip then
lists as distributions that do not exist on PyPI. Only ``.dist-info`` distributions are kept.
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

LOCK = Path(__file__).resolve().parent.parent / "requirements" / "lock.txt"
SKIP = {"pip"}  # setup_env.py pins pip itself before installing the lock


def main() -> None:
    """Write the lock file."""
    pins = {}
    for dist in importlib.metadata.distributions():
        path = getattr(dist, "_path", None)
        if path is None or not str(path).endswith(".dist-info"):
            continue
        name = dist.metadata["Name"]
        if name.lower() in SKIP:
            continue
        pins[name.lower()] = f"{name}=={dist.version}"
    header = [
        "# Exact pins of every wheel in the environment (ROS 2 Jazzy, build, libraries, tests).",
        "# Installed with --no-deps, so this list is complete. Regenerate: .venv/bin/python"
        " tools/freeze_lock.py",
    ]
    LOCK.write_text("\n".join([*header, *(pins[k] for k in sorted(pins))]) + "\n")


if __name__ == "__main__":
    main()
