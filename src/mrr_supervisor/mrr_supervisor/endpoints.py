"""Which node serves which arm joint: the joint -> module mapping of the robot description.

A joint driven by one CAN module is served by that module's joint driver, ``<namespace>/<module>``
(``~/state`` mrr_msgs/ModuleState, ``~/command`` mrr_msgs/ModuleCommand, ``~/set_mode``). The
joints driven together by several modules (the DAUJ wrist: ``wrist_yaw`` and ``wrist_pitch`` by
``wrist_m1`` and ``wrist_m3``, thesis ch. 4) are served by one group node (the wrist node,
``~/state`` mrr_msgs/WristState, ``~/command`` mrr_msgs/WristCommand, ``~/set_mode``), never by
the motor drivers directly. The mapping comes from ``mrr_description`` (``JointInfo.can_modules``),
so a new assembly needs no code change. No rclpy here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum

from mrr_supervisor.exceptions import ConfigError


class EndpointKind(Enum):
    """Interface of the node serving a joint."""

    MODULE = "module"  # one joint driver: ModuleState / ModuleCommand
    GROUP = "group"  # the wrist node: WristState / WristCommand, two joints


@dataclass(frozen=True)
class Endpoint:
    """One node the supervisor talks to.

    Attributes:
        node: fully qualified node name, e.g. ``/mrr/shoulder`` or ``/mrr/wrist``.
        kind: its interface.
        joints: the arm joints it serves, in the interface's index order (URDF order).
        modules: the CAN modules behind it (for messages).
    """

    node: str
    kind: EndpointKind
    joints: tuple[str, ...]
    modules: tuple[str, ...]

    def topic(self, leaf: str) -> str:
        """``<node>/<leaf>``, e.g. ``/mrr/shoulder/state``."""
        return f"{self.node}/{leaf}"


def build_endpoints(
    joint_names: Sequence[str],
    can_modules: Mapping[str, Sequence[str]],
    namespace: str = "/mrr",
    group_node: str = "/mrr/wrist",
) -> list[Endpoint]:
    """The nodes serving ``joint_names``, in the order the joints first appear.

    Args:
        joint_names: the arm joints (chain order).
        can_modules: joint -> names of the CAN modules that drive it (from the description).
        namespace: namespace of the joint drivers.
        group_node: node serving the joints driven by several modules together.

    Returns:
        One endpoint per node.

    Raises:
        ConfigError: a joint without a module, or more than one multi-module group (the wrist
            interface carries exactly one group of two joints).
    """
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    out: list[Endpoint] = []
    groups: dict[tuple[str, ...], list[str]] = {}
    for joint in joint_names:
        modules = tuple(can_modules.get(joint, ()))
        if not modules:
            raise ConfigError(
                f"joint '{joint}' has no CAN module in the robot description; "
                "the supervisor cannot command it"
            )
        if len(modules) == 1:
            out.append(Endpoint(f"{ns}/{modules[0]}", EndpointKind.MODULE, (joint,), modules))
        else:
            groups.setdefault(modules, []).append(joint)
    if len(groups) > 1:
        raise ConfigError(
            f"{len(groups)} groups of jointly driven joints ({list(groups.values())}); the "
            "supervisor supports one (the DAUJ wrist behind the wrist node)"
        )
    for modules, joints in groups.items():
        if len(joints) != 2:
            raise ConfigError(
                f"the jointly driven joints {joints} are not two; WristState/WristCommand "
                "carry exactly two joints"
            )
        first = min(joint_names.index(j) for j in joints)
        position = sum(1 for e in out if joint_names.index(e.joints[0]) < first)
        out.insert(position, Endpoint(group_node, EndpointKind.GROUP, tuple(joints), modules))
    return out


def joint_endpoint_map(endpoints: Sequence[Endpoint]) -> dict[str, tuple[Endpoint, int]]:
    """Joint -> (its endpoint, its index in that endpoint's interface)."""
    return {j: (e, k) for e in endpoints for k, j in enumerate(e.joints)}
