"""Assemblies: an arm as a chain of modules, turned into URDF through the module xacro macros.

An assembly file (``assemblies/<name>.yaml``) lists modules base to tip. Each entry names a module
``type`` (a key of ``modules/module_types.yaml``, whose values are that type's defaults) and its
parameters; each module mounts where the previous one ends. From that list this module builds a
xacro document that calls one macro per module, expands it with the ``xacro`` library, and
collects the metadata every other package needs (joint names, limits, rated torques, CAN node
ids), so that a new arm is a new YAML file and no code changes.

Conventions: SI units (m, kg, rad, N·m); angles in the YAML are degrees where the key ends in
``_deg``. All link frames keep the base orientation at the zero pose, so each joint's axis and
position are the ``w_i`` and ``q_i`` of the product-of-exponentials model (3-2), (3-3).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np
import xacro
import yaml

from mrr_description.exceptions import AssemblyError, UnknownJoint

XACRO_NS = "http://www.ros.org/wiki/xacro"


@dataclass(frozen=True)
class JointInfo:
    """One actuated joint of the arm, as the URDF names it.

    Attributes:
        name: URDF joint name, e.g. ``"shoulder"``.
        module: name of the assembly module it belongs to (``"wrist"`` for the DAUJ joints).
        module_type: module type, e.g. ``"mrr_joint"``.
        axis: unit joint axis in the parent link frame (= base frame at the zero pose).
        position: joint origin in the base frame at the zero pose (the point q_i of (3-53)), m.
        lower: lower position limit, rad.
        upper: upper position limit, rad.
        velocity: velocity limit, rad/s.
        rated_torque: rated output torque of the module type, N·m (the URDF ``effort``).
        can_modules: names of the CAN modules that drive this joint.
    """

    name: str
    module: str
    module_type: str
    axis: tuple[float, float, float]
    position: tuple[float, float, float]
    lower: float
    upper: float
    velocity: float
    rated_torque: float
    can_modules: tuple[str, ...]


@dataclass(frozen=True)
class CanModule:
    """One module on the CAN bus: what a joint driver serves.

    Attributes:
        name: module name, also the driver node's name (e.g. ``"wrist_m1"``).
        node_id: 7-bit CAN node id (1..127).
        module_type: module type, e.g. ``"dauj_wrist"``.
        rated_torque: rated output torque, N·m.
        lower: lower position limit of the module's own output, rad.
        upper: upper position limit of the module's own output, rad.
        velocity: velocity limit, rad/s.
        joints: URDF joints this module drives (two for a DAUJ motor, coupled by (4-11)..(4-16)).
        module_class: hardware class, ``"large"`` or ``"mrr2"``: firmware tuning, truth
            friction (``mrr_sim``) and nominal friction (``mrr_joint_driver``) are keyed by it.
    """

    name: str
    node_id: int
    module_type: str
    rated_torque: float
    lower: float
    upper: float
    velocity: float
    joints: tuple[str, ...]
    module_class: str = "mrr2"


@dataclass(frozen=True)
class ModuleClass:
    """A hardware class of joint module (``modules/module_classes.yaml``), SI units.

    Attributes:
        name: class name, e.g. ``"large"``.
        rated_torque: rated output torque, N·m.
        rotor_inertia: motor inertia reflected to the output, J_m, kg·m².
        bench_load_inertia: link + load inertia on the standalone module bench, J_l, kg·m².
        nominal_friction: the driver's nominal friction as a plain mapping (``positive`` and
            ``negative``, each ``coulomb``, ``static``, ``stribeck_velocity``, ``viscous``);
            ``mrr_model.modules`` turns it into a friction model.
    """

    name: str
    rated_torque: float
    rotor_inertia: float
    bench_load_inertia: float
    nominal_friction: Mapping[str, Any]


def load_module_classes(modules_dir: Path) -> dict[str, ModuleClass]:
    """Read ``modules_dir/module_classes.yaml``.

    Raises:
        AssemblyError: the file is missing or malformed; the message names the class and key.
    """
    path = modules_dir / "module_classes.yaml"
    data = _read_yaml(path)
    if not isinstance(data, Mapping) or not data:
        raise AssemblyError(str(path), "expected a mapping of module classes")
    classes: dict[str, ModuleClass] = {}
    for name, raw in data.items():
        if not isinstance(raw, Mapping):
            raise AssemblyError(str(path), f"class '{name}': expected a mapping")
        try:
            classes[str(name)] = ModuleClass(
                name=str(name),
                rated_torque=float(raw["rated_torque"]),
                rotor_inertia=float(raw["rotor_inertia"]),
                bench_load_inertia=float(raw["bench_load_inertia"]),
                nominal_friction=dict(raw["nominal_friction"]),
            )
        except KeyError as exc:
            raise AssemblyError(str(path), f"class '{name}': missing {exc.args[0]}") from None
        except (TypeError, ValueError) as exc:
            raise AssemblyError(str(path), f"class '{name}': {exc}") from None
    return classes


@dataclass(frozen=True)
class Assembly:
    """An arm: its module chain and the metadata of its joints and CAN modules.

    Attributes:
        name: assembly name (the YAML file's stem).
        description: one line saying what arm this is.
        base_frame: root link of the URDF.
        source: the assembly file.
        modules_dir: directory holding the module xacro files and their type defaults.
        joints: actuated joints, base to tip.
        can_modules: modules on the CAN bus, base to tip.
        frames: named frames the modules declare (e.g. ``wrist_center``, ``tool``).
        frame_positions: each named frame's origin in the base frame at the zero pose, m.
    """

    name: str
    description: str
    base_frame: str
    source: Path
    modules_dir: Path
    joints: tuple[JointInfo, ...]
    can_modules: tuple[CanModule, ...]
    frames: tuple[str, ...]
    frame_positions: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    _xacro: str = field(repr=False, default="")

    @property
    def joint_names(self) -> list[str]:
        """Actuated joint names, base to tip."""
        return [j.name for j in self.joints]

    @property
    def can_module_names(self) -> list[str]:
        """CAN module names, base to tip."""
        return [m.name for m in self.can_modules]

    def joint(self, name: str) -> JointInfo:
        """The joint called ``name``; raises :class:`UnknownJoint` naming the others."""
        for j in self.joints:
            if j.name == name:
                return j
        raise UnknownJoint("joint", name, self.joint_names)

    def can_module(self, name: str) -> CanModule:
        """The CAN module called ``name``; raises :class:`UnknownJoint` naming the others."""
        for m in self.can_modules:
            if m.name == name:
                return m
        raise UnknownJoint("CAN module", name, self.can_module_names)

    def xacro_text(self) -> str:
        """The generated top-level xacro document (one macro call per module)."""
        return self._xacro

    def urdf(self) -> str:
        """Expand the modules' xacro macros into URDF text."""
        try:
            doc = xacro.parse(self._xacro)
            xacro.process_doc(doc)
        except xacro.XacroException as exc:
            raise AssemblyError(str(self.source), f"xacro failed: {exc}") from exc
        return doc.toprettyxml(indent="  ")


@dataclass
class _Mount:
    """Where the next module attaches: a link and an offset in that link's frame (m)."""

    link: str
    offset: np.ndarray
    base_position: np.ndarray  # the same point in the base frame at the zero pose


@dataclass
class _Built:
    """What one module contributes."""

    macro: str
    attrs: dict[str, str]
    mount: _Mount
    joints: list[JointInfo] = field(default_factory=list)
    can_modules: list[CanModule] = field(default_factory=list)
    frames: list[tuple[str, tuple[float, float, float]]] = field(default_factory=list)


def _fmt(value: float) -> str:
    return f"{float(value):.10g}"


def _t3(value: np.ndarray) -> tuple[float, float, float]:
    return (float(value[0]), float(value[1]), float(value[2]))


def _vec(value: np.ndarray | list[float]) -> str:
    return " ".join(_fmt(v) for v in value)


def rpy_z_to(direction: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw (URDF fixed-axis XYZ) of a rotation that turns +z onto ``direction``.

    Used to lay a cylinder (local z axis) along a joint axis or a link tube.

    Args:
        direction: any non-zero 3-vector.

    Returns:
        (roll, pitch, yaw) in rad, with R = Rz(yaw) Ry(pitch) Rx(roll) and R z = d / |d|.
    """
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, d))
    if c > 1.0 - 1e-12:
        return np.zeros(3)
    if c < -1.0 + 1e-12:
        return np.array([math.pi, 0.0, 0.0])
    k = np.cross(z, d)
    s = float(np.linalg.norm(k))
    k = k / s
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    R = np.eye(3) + s * K + (1.0 - c) * (K @ K)  # Rodrigues, as (3-12)
    roll = math.atan2(R[2, 1], R[2, 2])
    pitch = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    yaw = math.atan2(R[1, 0], R[0, 0])
    return np.array([roll, pitch, yaw])


class _Entry:
    """One module entry with its type defaults merged in, and typed accessors that explain."""

    def __init__(
        self,
        source: str,
        index: int,
        raw: Mapping[str, Any],
        defaults: Mapping,
        classes: Mapping[str, ModuleClass],
    ) -> None:
        self.source = source
        self.classes = classes
        self.values: dict[str, Any] = {**defaults, **raw}
        self.name = str(self.values.get("name", ""))
        self.type = str(self.values["type"])
        if not self.name:
            raise AssemblyError(source, f"module #{index} ({self.type}) has no 'name'")
        # the rating is the hardware class's unless the type or the entry sets one
        if "module_class" in self.values and "rated_torque" not in self.values:
            self.values["rated_torque"] = classes[self.module_class()].rated_torque

    def _fail(self, problem: str) -> AssemblyError:
        return AssemblyError(self.source, f"module '{self.name}' ({self.type}): {problem}")

    def get(self, key: str) -> Any:
        if key not in self.values:
            raise self._fail(f"missing parameter '{key}'")
        return self.values[key]

    def number(self, key: str) -> float:
        value = self.get(key)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self._fail(f"'{key}' must be a number, got {value!r}")
        return float(value)

    def vector(self, key: str, *, nonzero: bool = False) -> np.ndarray:
        value = self.get(key)
        if not isinstance(value, list | tuple) or len(value) != 3:
            raise self._fail(f"'{key}' must be a list of 3 numbers, got {value!r}")
        vec = np.array([float(v) for v in value])
        if nonzero and np.linalg.norm(vec) < 1e-9:
            raise self._fail(f"'{key}' must not be zero")
        return vec

    def axis(self, key: str = "axis") -> np.ndarray:
        vec = self.vector(key, nonzero=True)
        return vec / np.linalg.norm(vec)

    def limits(self, prefix: str = "") -> tuple[float, float]:
        lower = math.radians(self.number(f"{prefix}lower_deg"))
        upper = math.radians(self.number(f"{prefix}upper_deg"))
        if not lower < upper:
            raise self._fail(f"{prefix}lower_deg must be below {prefix}upper_deg")
        return lower, upper

    def module_class(self) -> str:
        value = self.get("module_class")
        if value not in self.classes:
            raise self._fail(f"module_class must be one of {sorted(self.classes)}, got {value!r}")
        return str(value)

    def node_id(self, value: Any = None, *, owner: str | None = None) -> int:
        node = self.get("can_node_id") if value is None else value
        if isinstance(node, bool) or not isinstance(node, int) or not 1 <= node <= 127:
            who = owner or self.name
            raise self._fail(f"CAN node id of '{who}' must be an integer 1..127, got {node!r}")
        return node


def _joint_position(mount: _Mount, xyz: np.ndarray) -> np.ndarray:
    return mount.base_position + (xyz - mount.offset)


def _build_mrr_joint(e: _Entry, mount: _Mount) -> _Built:
    axis = e.axis()
    tube = e.vector("tube", nonzero=True)
    xyz = mount.offset + e.vector("origin")
    lower, upper = e.limits()
    rated, velocity = e.number("rated_torque"), e.number("velocity")
    position = _joint_position(mount, xyz)
    attrs = {
        "name": e.name,
        "parent": mount.link,
        "xyz": _vec(xyz),
        "axis": _vec(axis),
        "lower": _fmt(lower),
        "upper": _fmt(upper),
        "effort": _fmt(rated),
        "velocity": _fmt(velocity),
        "housing_mass": _fmt(e.number("housing_mass")),
        "housing_radius": _fmt(e.number("housing_radius")),
        "housing_length": _fmt(e.number("housing_length")),
        "housing_rpy": _vec(rpy_z_to(axis)),
        "tube_mass": _fmt(e.number("tube_mass")),
        "tube_radius": _fmt(e.number("tube_radius")),
        "tube_length": _fmt(float(np.linalg.norm(tube))),
        "tube_center": _vec(0.5 * tube),
        "tube_rpy": _vec(rpy_z_to(tube)),
    }
    joint = JointInfo(
        e.name, e.name, e.type, _t3(axis), _t3(position), lower, upper, velocity, rated,
        (e.name,),
    )  # fmt: skip
    module = CanModule(
        e.name, e.node_id(), e.type, rated, lower, upper, velocity, (e.name,), e.module_class()
    )
    new_mount = _Mount(f"{e.name}_tube", tube, position + tube)
    return _Built("mrr_joint", attrs, new_mount, [joint], [module])


def _build_dauj_wrist(e: _Entry, mount: _Mount) -> _Built:
    yaw, pitch = e.get("yaw"), e.get("pitch")
    if not isinstance(yaw, Mapping) or not isinstance(pitch, Mapping):
        raise e._fail("'yaw' and 'pitch' must each be a mapping with 'name' and 'axis'")
    sub_yaw = _Entry(e.source, 0, {"type": e.type, **yaw}, {}, e.classes)
    sub_pitch = _Entry(e.source, 0, {"type": e.type, **pitch}, {}, e.classes)
    yaw_axis, pitch_axis = sub_yaw.axis(), sub_pitch.axis()
    xyz = mount.offset + e.vector("origin")
    lower, upper = e.limits()
    m_lower, m_upper = (lower, upper) if e.type == "spherical_wrist" else e.limits("motor_")
    rated, velocity = e.number("rated_torque"), e.number("velocity")
    position = _joint_position(mount, xyz)
    names = (sub_yaw.name, sub_pitch.name)
    direct = e.type == "spherical_wrist"
    if direct:
        # each joint its own module (the rigid spherical wrist of thesis 3.4 / 5.4's model)
        motor_names: tuple[str, ...] = names
        motors: Any = [yaw, pitch]
        if "motors" in e.values:
            raise e._fail("a spherical_wrist has no 'motors': give yaw and pitch a can_node_id")
    else:
        motors = e.get("motors")
        if not isinstance(motors, list) or len(motors) != 2:
            raise e._fail("'motors' must list the two motor modules (name, can_node_id)")
        motor_names = tuple(str(m.get("name", "")) for m in motors)
        if not all(motor_names):
            raise e._fail("every motor needs a 'name'")
    attrs = {
        "name": e.name,
        "parent": mount.link,
        "xyz": _vec(xyz),
        "yaw_name": names[0],
        "yaw_axis": _vec(yaw_axis),
        "pitch_name": names[1],
        "pitch_axis": _vec(pitch_axis),
        "lower": _fmt(lower),
        "upper": _fmt(upper),
        "effort": _fmt(rated),
        "velocity": _fmt(velocity),
        "mass": _fmt(e.number("mass")),
        "radius": _fmt(e.number("radius")),
    }
    joints = [
        JointInfo(
            n,
            e.name,
            e.type,
            _t3(a),
            _t3(position),
            lower,
            upper,
            velocity,
            rated,
            (n,) if direct else motor_names,
        )
        for n, a in zip(names, (yaw_axis, pitch_axis), strict=True)
    ]
    modules = [
        CanModule(
            name,
            e.node_id(m.get("can_node_id"), owner=name),
            e.type,
            rated,
            lower if direct else m_lower,
            upper if direct else m_upper,
            velocity,
            (name,) if direct else names,
            e.module_class(),
        )
        for name, m in zip(motor_names, motors, strict=True)
    ]
    new_mount = _Mount(f"{names[1]}_link", np.zeros(3), position)
    return _Built("dauj_wrist", attrs, new_mount, joints, modules)


def _build_gripper_roll(e: _Entry, mount: _Mount) -> _Built:
    axis = e.axis()
    xyz = mount.offset + e.vector("origin")
    lower, upper = e.limits()
    rated, velocity = e.number("rated_torque"), e.number("velocity")
    length = e.number("length")
    position = _joint_position(mount, xyz)
    wrist_frame, tool_frame = str(e.get("wrist_frame")), str(e.get("tool_frame"))
    attrs = {
        "name": e.name,
        "parent": mount.link,
        "xyz": _vec(xyz),
        "axis": _vec(axis),
        "axis_rpy": _vec(rpy_z_to(axis)),
        "lower": _fmt(lower),
        "upper": _fmt(upper),
        "effort": _fmt(rated),
        "velocity": _fmt(velocity),
        "motor_mass": _fmt(e.number("motor_mass")),
        "hand_mass": _fmt(e.number("hand_mass")),
        "length": _fmt(length),
        "tool_xyz": _vec(length * axis),
        "wrist_frame": wrist_frame,
        "tool_frame": tool_frame,
    }
    joint = JointInfo(
        e.name, e.name, e.type, _t3(axis), _t3(position), lower, upper, velocity, rated,
        (e.name,),
    )  # fmt: skip
    module = CanModule(
        e.name, e.node_id(), e.type, rated, lower, upper, velocity, (e.name,), e.module_class()
    )
    new_mount = _Mount(tool_frame, np.zeros(3), position + length * axis)
    frames = [(wrist_frame, _t3(position)), (tool_frame, _t3(position + length * axis))]
    return _Built("gripper_roll", attrs, new_mount, [joint], [module], frames)


def _build_fixed_base(e: _Entry, mount: _Mount, keys: tuple[str, ...], macro: str) -> _Built:
    if np.linalg.norm(mount.offset) > 1e-12:
        raise e._fail("a base module must come first, right on the base frame")
    attrs = {"name": e.name, "parent": mount.link}
    attrs.update({k: _fmt(e.number(k)) for k in keys})
    top = np.array([0.0, 0.0, e.number("height")])
    return _Built(macro, attrs, _Mount(e.name, top, mount.base_position + top))


def _build_lla_cart(e: _Entry, mount: _Mount) -> _Built:
    keys = ("length", "width", "height", "axis_to_front", "mass")
    return _build_fixed_base(e, mount, keys, "lla_cart")


def _build_pedestal(e: _Entry, mount: _Mount) -> _Built:
    return _build_fixed_base(e, mount, ("height", "radius", "mass"), "pedestal")


def _build_tool_frame(e: _Entry, mount: _Mount) -> _Built:
    xyz = mount.offset + e.vector("origin")
    attrs = {"name": e.name, "parent": mount.link, "xyz": _vec(xyz)}
    position = _joint_position(mount, xyz)
    return _Built(
        "tool_frame", attrs, _Mount(e.name, np.zeros(3), position), frames=[(e.name, _t3(position))]
    )


_BUILDERS: dict[str, Callable[[_Entry, _Mount], _Built]] = {
    "mrr_joint": _build_mrr_joint,
    "dauj_wrist": _build_dauj_wrist,
    "gripper_roll": _build_gripper_roll,
    "lla_cart": _build_lla_cart,
    "pedestal": _build_pedestal,
    "tool_frame": _build_tool_frame,
}


def _read_yaml(path: Path) -> Any:
    try:
        with path.open(encoding="utf-8") as stream:
            return yaml.safe_load(stream)
    except OSError as exc:
        raise AssemblyError(str(path), f"cannot read: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        raise AssemblyError(str(path), f"invalid YAML: {exc}") from exc


def parse_assembly(path: Path, modules_dir: Path) -> Assembly:
    """Read an assembly file and build its xacro document and metadata.

    Args:
        path: the assembly YAML file.
        modules_dir: directory with ``module_types.yaml`` and the ``<macro>.xacro`` files.

    Returns:
        The assembly; call :meth:`Assembly.urdf` for the URDF text.

    Raises:
        AssemblyError: the file is malformed; the message names the module and the problem.
    """
    source = str(path)
    data = _read_yaml(path)
    types = _read_yaml(modules_dir / "module_types.yaml")
    classes = load_module_classes(modules_dir)
    if not isinstance(data, Mapping) or not isinstance(data.get("modules"), list):
        raise AssemblyError(source, "expected a mapping with a 'modules' list")
    base_frame = str(data.get("base_frame", "mrr_base"))
    name = str(data.get("name", path.stem))
    mount = _Mount(base_frame, np.zeros(3), np.zeros(3))
    built: list[_Built] = []
    for index, raw in enumerate(data["modules"]):
        if not isinstance(raw, Mapping) or "type" not in raw:
            raise AssemblyError(source, f"module #{index} needs a 'type'")
        module_type = str(raw["type"])
        macro = types.get(module_type, {}).get("macro") if isinstance(types, Mapping) else None
        if macro not in _BUILDERS:
            known = sorted(t for t, v in types.items() if v.get("macro") in _BUILDERS)
            raise AssemblyError(
                source, f"module #{index}: unknown type '{module_type}'; known: {', '.join(known)}"
            )
        entry = _Entry(source, index, raw, types[module_type], classes)
        part = _BUILDERS[macro](entry, mount)
        built.append(part)
        mount = part.mount

    joints = [j for b in built for j in b.joints]
    can_modules = [m for b in built for m in b.can_modules]
    frame_positions = {f: p for b in built for f, p in b.frames}
    frames = [f for b in built for f, _ in b.frames]
    for kind, names in (
        ("joint", [j.name for j in joints]),
        ("CAN module", [m.name for m in can_modules]),
        ("CAN node id", [str(m.node_id) for m in can_modules]),
        ("frame", frames),
    ):
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise AssemblyError(source, f"duplicate {kind}: {', '.join(duplicates)}")

    macros = sorted({b.macro for b in built})
    lines = [
        '<?xml version="1.0"?>',
        f'<robot name={quoteattr(name)} xmlns:xacro="{XACRO_NS}">',
        f"  <!-- Generated from {path.name} by mrr_description; edit the assembly file. -->",
        f"  <xacro:include filename={quoteattr(str(modules_dir / 'common.xacro'))}/>",
    ]
    lines += [
        f"  <xacro:include filename={quoteattr(str(modules_dir / (m + '.xacro')))}/>"
        for m in macros
    ]
    lines += [
        "  <xacro:mrr_materials/>",
        f"  <link name={quoteattr(base_frame)}>",
        '    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>',
        "    </inertial>",
        "  </link>",
    ]
    for b in built:
        attrs = " ".join(f"{k}={quoteattr(v)}" for k, v in b.attrs.items())
        lines.append(f"  <xacro:{b.macro} {attrs}/>")
    lines.append("</robot>")
    return Assembly(
        name=name,
        description=str(data.get("description", "")),
        base_frame=base_frame,
        source=path,
        modules_dir=modules_dir,
        joints=tuple(joints),
        can_modules=tuple(can_modules),
        frames=tuple(frames),
        frame_positions=frame_positions,
        _xacro="\n".join(lines) + "\n",
    )
