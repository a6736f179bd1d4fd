"""Every import of every package is declared in its package.xml.

Each ament_python package's imports (``ast``, every module of the package for ``exec_depend``,
its ``test/`` and ``benchmarks/`` for ``test_depend``) are mapped to rosdep keys: a ROS package
(one the ament index knows) is its own key; a Python library maps through :data:`IMPORT_KEYS`,
whose keys were read from ros/rosdistro's ``rosdep/python.yaml`` and ``jazzy/distribution.yaml``
(August 2026). A library without a rosdep key is declared by a ``<!-- pip: NAME -->`` note. A
workspace package that depends on this one cannot be declared back (colcon orders test
dependencies too, and would find a cycle); a ``<!-- cycle: NAME -->`` note names it, and the
test checks that the cycle is real.
"""

from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE_DIRS = sorted(
    p.parent for p in [*ROOT.glob("src/*/package.xml"), ROOT / "urdf" / "package.xml"]
)

#: Python import name -> rosdep key ("pip:NAME" where rosdep has none).
IMPORT_KEYS = {
    "yaml": "python3-yaml",
    "numpy": "python3-numpy",
    "can": "python3-can",
    "cantools": "python3-cantools-pip",
    "msgpack": "python3-msgpack",
    "matplotlib": "python3-matplotlib",
    "pytest": "python3-pytest",
    "hypothesis": "python3-hypothesis",
    "rich": "python3-rich",
    "pybullet": "python3-pybullet-pip",
    "rosbags": "python3-rosbags-pip",
    "mcap_ros2": "mcap-ros2-support",
    "pinocchio": "pinocchio",  # a released Jazzy package (ros-jazzy-pinocchio); `pin` on PyPI
    "xacro": "xacro",  # a released ROS package; the xacro wheel here
    "mcap": "pip:mcap",
    # the view and the video (rosdep keys unverified here, so declared as pip notes)
    "foxglove": "pip:foxglove-sdk",
    "mcap_protobuf": "pip:mcap-protobuf-support",
    "google": "pip:protobuf",
    "imageio": "pip:imageio",
    "websockets": "pip:websockets",
    "PIL": "python3-pil",
    # the MCAP chunk compressions (rosdep keys unverified here)
    "lz4": "pip:lz4",
    "zstandard": "pip:zstandard",
}
_RUN_TAGS = ("depend", "exec_depend", "build_export_depend")
_TEST_TAGS = ("depend", "exec_depend", "test_depend")


def _imports(paths: list[Path]) -> dict[str, set[str]]:
    """Top-level imported names (absolute imports only) -> the files that import them."""
    found: dict[str, set[str]] = {}
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                found.setdefault(name.split(".")[0], set()).add(path.name)
    return found


def _manifest(package_dir: Path) -> tuple[str, dict[str, set[str]], set[str], set[str]]:
    """Name, dependencies by tag, pip notes and cycle notes of a package.xml."""
    text = (package_dir / "package.xml").read_text(encoding="utf-8")
    root = ET.fromstring(text)
    deps: dict[str, set[str]] = {}
    for element in root:
        if element.tag.endswith("depend"):
            deps.setdefault(element.tag, set()).add((element.text or "").strip())
    pip = set(re.findall(r"<!--\s*pip:\s*([A-Za-z0-9_.-]+)", text))
    cycles = set(re.findall(r"<!--\s*cycle:\s*([A-Za-z0-9_]+)", text))
    return root.findtext("name", ""), deps, pip, cycles


def _ros_packages() -> set[str]:
    from ament_index_python.packages import get_packages_with_prefixes

    return set(get_packages_with_prefixes())


def _depends_on(package: str, target: str, manifests: dict[str, dict[str, set[str]]]) -> bool:
    """True if workspace package ``package`` depends on ``target``, directly or not."""
    seen, todo = set(), [package]
    while todo:
        name = todo.pop()
        for deps in manifests.get(name, {}).values():
            if target in deps:
                return True
            todo += [d for d in deps if d in manifests and d not in seen]
            seen |= deps
    return False


def _python_files(package_dir: Path, test: bool) -> list[Path]:
    if test:
        dirs = [package_dir / "test", package_dir / "benchmarks"]
    else:
        dirs = [d for d in package_dir.iterdir() if (d / "__init__.py").is_file()]
    return sorted(f for d in dirs if d.is_dir() for f in d.rglob("*.py"))


def undeclared(package_dir: Path, ros: set[str], manifests) -> list[str]:
    """The imports of a package its package.xml does not declare, each with why."""
    name, deps, pip, cycles = _manifest(package_dir)
    problems = []
    for test, tags in ((False, _RUN_TAGS), (True, _TEST_TAGS)):
        declared = set().union(*(deps.get(t, set()) for t in tags))
        paths = _python_files(package_dir, test)
        local = {path.stem for path in paths}  # a benchmark importing its sibling script
        for module, files in sorted(_imports(paths).items()):
            if module in sys.stdlib_module_names or module == name or module in local:
                continue
            where = f"{name}: '{module}' ({', '.join(sorted(files))})"
            if module in ros:
                if module in cycles and _depends_on(module, name, manifests):
                    continue
                if module not in declared:
                    tag = "test_depend" if test else "exec_depend"
                    problems.append(f"{where} needs <{tag}>{module}</{tag}>")
                continue
            key = IMPORT_KEYS.get(module)
            if key is None:
                problems.append(f"{where} is not in IMPORT_KEYS: add its rosdep key there")
            elif key.startswith("pip:"):
                if key[4:] not in pip:
                    problems.append(f"{where} has no rosdep key: needs <!-- pip: {key[4:]} -->")
            elif key not in declared:
                tag = "test_depend" if test else "exec_depend"
                problems.append(f"{where} needs <{tag}>{key}</{tag}>")
    return problems


@pytest.fixture(scope="module")
def context():
    manifests = {}
    for d in PACKAGE_DIRS:
        name, deps, _pip, _cycles = _manifest(d)
        manifests[name] = deps
    return _ros_packages(), manifests


@pytest.mark.parametrize("package_dir", PACKAGE_DIRS, ids=lambda p: p.name)
def test_every_import_is_declared(package_dir: Path, context) -> None:
    ros, manifests = context
    assert undeclared(package_dir, ros, manifests) == []


@pytest.mark.parametrize("package_dir", PACKAGE_DIRS, ids=lambda p: p.name)
def test_every_declared_key_exists_in_rosdep(package_dir: Path, context) -> None:
    """A key that is neither a ROS package nor one of IMPORT_KEYS' (checked) keys: a typo."""
    ros, manifests = context
    known = set(IMPORT_KEYS.values())
    name, deps, _pip, cycles = _manifest(package_dir)
    for key in set().union(*deps.values()):
        assert key in ros or key in known, f"{name}: '{key}' is not a rosdep key we know"
    for other in cycles:
        assert _depends_on(other, name, manifests), f"{name}: no cycle with '{other}'"


def test_the_check_finds_a_missing_declaration(tmp_path: Path, context) -> None:
    ros, manifests = context
    pkg = tmp_path / "demo_pkg"
    (pkg / "demo_pkg").mkdir(parents=True)
    (pkg / "demo_pkg" / "__init__.py").write_text("")
    (pkg / "demo_pkg" / "node.py").write_text(
        "import numpy\nimport mcap\nfrom std_msgs.msg import String\n"
    )
    (pkg / "package.xml").write_text(
        "<package format='3'><name>demo_pkg</name><exec_depend>python3-numpy</exec_depend>"
        "</package>"
    )
    problems = undeclared(pkg, ros, manifests)
    assert any("'mcap'" in p and "pip: mcap" in p for p in problems)
    assert any("<exec_depend>std_msgs</exec_depend>" in p for p in problems)
    assert not any("'numpy'" in p for p in problems)
