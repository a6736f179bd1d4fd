"""Commands the ``mrr`` tool suggests, spelled so that they work when pasted.

``./mrr`` is the entry point (README); a hint names it relative to where the user is: ``./mrr``
in the checkout's root, its absolute path elsewhere. The arguments are shell-quoted.
``test_hints.py`` runs every hint the tool prints.
"""

from __future__ import annotations

import os
import shlex
from pathlib import Path


def mrr_command(*args: object, cwd: Path | None = None, root: str | None = None) -> str:
    """The shell command that runs ``mrr ARGS...`` from ``cwd`` (default: the current one).

    ``root`` is the checkout (default: ``MRR_ROOT``, which ``./mrr`` sets); without one, the
    command is plain ``mrr`` (a ROS install that put it on PATH).
    """
    root = root if root is not None else os.environ.get("MRR_ROOT", "")
    here = Path(cwd or Path.cwd()).resolve()
    if not root:
        program = "mrr"
    elif Path(root).resolve() == here:
        program = "./mrr"
    else:
        program = shlex.quote(str(Path(root).resolve() / "mrr"))
    return " ".join([program, *(shlex.quote(str(a)) for a in args)])
