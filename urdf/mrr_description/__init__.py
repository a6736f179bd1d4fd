"""The MRR robot description: module xacro macros and one assembly file per arm.

Every other package takes the arm from here::

    import mrr_description
    urdf_text = mrr_description.load("thesis_arm")          # URDF via the xacro library
    arm = mrr_description.get_assembly("thesis_arm")        # joints, limits, CAN node ids
    mrr_description.list_assemblies()                        # ["thesis_arm", "three_module"]

Files are found in the installed share directory (ament index) and, as a fallback or for
assemblies added since the last build, in the source tree. An assembly may also be given as a
path to a YAML file.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from mrr_description.assembly import (
    Assembly,
    CanModule,
    JointInfo,
    ModuleClass,
    load_module_classes,
    parse_assembly,
    rpy_z_to,
)
from mrr_description.exceptions import (
    AssemblyError,
    DescriptionError,
    UnknownAssembly,
    UnknownJoint,
)

PACKAGE = "mrr_description"
DEFAULT_ASSEMBLY = "thesis_arm"
_SOURCE_ROOT = Path(__file__).resolve().parent.parent

__all__ = [
    "DEFAULT_ASSEMBLY",
    "Assembly",
    "AssemblyError",
    "CanModule",
    "DescriptionError",
    "JointInfo",
    "ModuleClass",
    "UnknownAssembly",
    "UnknownJoint",
    "assembly_file",
    "get_assembly",
    "list_assemblies",
    "load",
    "module_classes",
    "rpy_z_to",
    "search_roots",
]


def search_roots() -> list[Path]:
    """Directories holding ``assemblies/`` and ``modules/``: installed share first, then source."""
    roots: list[Path] = []
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )

        with contextlib.suppress(PackageNotFoundError, OSError, ValueError):
            roots.append(Path(get_package_share_directory(PACKAGE)))
    except ImportError:
        pass
    if (_SOURCE_ROOT / "assemblies").is_dir():
        roots.append(_SOURCE_ROOT)
    return [r for r in dict.fromkeys(roots) if (r / "assemblies").is_dir()]


def list_assemblies() -> list[str]:
    """Names of all assembly files found, sorted."""
    names = {p.stem for root in search_roots() for p in (root / "assemblies").glob("*.yaml")}
    return sorted(names)


def assembly_file(name: str) -> tuple[Path, Path]:
    """Locate an assembly.

    Args:
        name: an assembly name (``"thesis_arm"``) or a path to an assembly YAML file.

    Returns:
        (assembly file, modules directory).

    Raises:
        UnknownAssembly: no such assembly; the message lists the available ones.
    """
    roots = search_roots()
    candidate = Path(name)
    if candidate.suffix in (".yaml", ".yml") and candidate.is_file():
        if not roots:
            raise UnknownAssembly(name, [])
        return candidate.resolve(), roots[0] / "modules"
    for root in roots:
        path = root / "assemblies" / f"{name}.yaml"
        if path.is_file():
            return path, root / "modules"
    raise UnknownAssembly(name, list_assemblies())


def get_assembly(name: str = DEFAULT_ASSEMBLY) -> Assembly:
    """The assembly ``name`` with its joint and CAN module metadata (see :class:`Assembly`)."""
    path, modules_dir = assembly_file(name)
    return parse_assembly(path, modules_dir)


def module_classes() -> dict[str, ModuleClass]:
    """The hardware classes of joint module (``modules/module_classes.yaml``), by name.

    Raises:
        UnknownAssembly: no description directory is found.
        AssemblyError: the file is malformed.
    """
    roots = search_roots()
    if not roots:
        raise UnknownAssembly("module_classes", [])
    return load_module_classes(roots[0] / "modules")


def load(assembly: str = DEFAULT_ASSEMBLY) -> str:
    """URDF text of an assembly, expanded from the module macros by the ``xacro`` library.

    Args:
        assembly: assembly name or path to an assembly YAML file.

    Returns:
        The URDF document as a string.
    """
    return get_assembly(assembly).urdf()
