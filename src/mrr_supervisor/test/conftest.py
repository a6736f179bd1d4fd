"""Fixtures: the thesis arm's robot description, real and hand-built.

``thesis_urdf`` is the project's description (``mrr_description.load("thesis_arm")``), the one
the sim loads. ``synthetic_urdf`` is a small URDF written here from the fixed conventions of
the thesis arm (mrr_base on the waist axis at ground level, zero pose extended along +y, the
joint axes of (3-3)) with deliberately awkward extras (a root link above ``mrr_base`` with a
movable joint, a continuous waist, finger joints), so that the model's chain extraction and
coordinate handling are tested on something the description does not do.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]


def _inertial(mass: float, xyz: str = "0 0 0", i: float = 1e-3) -> str:
    return (
        f'<inertial><origin xyz="{xyz}"/><mass value="{mass}"/>'
        f'<inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial>'
    )


def _joint(  # noqa: PLR0917 - a URDF joint has this many fields
    name, kind, parent, child, xyz, axis="0 0 1", lower=-2.0, upper=2.0, effort=150.0
):
    limit = (
        ""
        if kind == "fixed"
        else f'<limit lower="{lower}" upper="{upper}" effort="{effort}" velocity="1.0"/>'
    )
    ax = "" if kind == "fixed" else f'<axis xyz="{axis}"/>'
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="0 0 0"/>{ax}{limit}</joint>'
    )


def build_synthetic_urdf(*, continuous_waist: bool = False, extras: bool = True) -> str:
    """The thesis arm of Fig. 3-5 with the masses of 5.4.1, written directly as URDF."""
    links = [
        ("world", ""),
        ("cart", _inertial(45.0, "0 0 0.085", 1.0)),
        ("mrr_base", ""),
        ("waist_link", _inertial(1.5, "0 0 0.45", 0.01)),
        ("shoulder_link", _inertial(0.5, "0 0.19 0", 0.006)),
        ("elbow_link", _inertial(1.3 + 1.5, "0 0.17 0", 0.02)),
        ("wrist_yaw_link", _inertial(0.6, "0 0 0", 2e-3)),
        ("wrist_pitch_link", _inertial(0.6, "0 0.02 0", 2e-3)),
        ("gripper_roll_link", _inertial(0.4, "0 0.12 0", 1e-3)),
        ("wrist_center", ""),
        ("tool", ""),
    ]
    joints = [
        _joint("cart_to_base", "fixed", "cart", "mrr_base", "0.1 0 0"),
        _joint(
            "waist",
            "continuous" if continuous_waist else "revolute",
            "mrr_base",
            "waist_link",
            "0 0 0",
            "0 0 1",
            -3.14159,
            3.14159,
        ),
        _joint("shoulder", "revolute", "waist_link", "shoulder_link", "0 0 0.62", "-1 0 0"),
        _joint("elbow", "revolute", "shoulder_link", "elbow_link", "0 0.38 0", "-1 0 0"),
        _joint(
            "wrist_yaw",
            "revolute",
            "elbow_link",
            "wrist_yaw_link",
            "0 0.38 0",
            "0 0 1",
            -0.52,
            0.52,
        ),
        _joint(
            "wrist_pitch",
            "revolute",
            "wrist_yaw_link",
            "wrist_pitch_link",
            "0 0 0",
            "-1 0 0",
            -0.52,
            0.52,
            20.0,
        ),
        _joint(
            "gripper_roll",
            "revolute",
            "wrist_pitch_link",
            "gripper_roll_link",
            "0 0 0",
            "0 1 0",
            -3.14,
            3.14,
            10.0,
        ),
        _joint("wrist_center_joint", "fixed", "gripper_roll_link", "wrist_center", "0 0 0"),
        _joint("tool_joint", "fixed", "gripper_roll_link", "tool", "0 0.2 0"),
    ]
    if extras:
        # A movable joint above mrr_base and a finger below the tool's parent, both not arm.
        joints.insert(
            0, _joint("cart_slide", "prismatic", "world", "cart", "0 0 0", "1 0 0", -5, 5, 500)
        )
        links.append(("finger", _inertial(0.05, "0 0.05 0", 1e-5)))
        joints.append(
            _joint(
                "finger_joint",
                "prismatic",
                "gripper_roll_link",
                "finger",
                "0.02 0.15 0",
                "1 0 0",
                0.0,
                0.04,
                5.0,
            )
        )
    else:
        joints.insert(0, _joint("world_to_cart", "fixed", "world", "cart", "0 0 0"))
    body = "".join(f'<link name="{n}">{inertial}</link>' for n, inertial in links)
    return f'<?xml version="1.0"?><robot name="thesis_arm_test">{body}{"".join(joints)}</robot>'


def _load_description() -> str | None:
    try:
        import mrr_description  # noqa: F401
    except ImportError:
        sys.path.insert(0, str(REPO / "urdf"))
    try:
        from mrr_description import load
    except ImportError:
        return None
    return load(assembly="thesis_arm")


@pytest.fixture(scope="session")
def thesis_urdf() -> str:
    """The project's thesis_arm description text."""
    text = _load_description()
    if text is None:
        pytest.fail("mrr_description.load is not importable; the description package is required")
    return text


@pytest.fixture(scope="session")
def synthetic_urdf() -> str:
    """A hand-written thesis-arm URDF with a movable joint above mrr_base and a finger."""
    return build_synthetic_urdf()


@pytest.fixture(scope="session")
def continuous_waist_urdf() -> str:
    """The hand-written URDF with a continuous waist (Pinocchio stores it as cos/sin)."""
    return build_synthetic_urdf(continuous_waist=True)
