"""The module table: every CAN module of an arm with its node id, class, limits and rating.

Nothing here is typed in by hand: the modules, their node ids and limits come from the
assembly file (``urdf/assemblies/<arm>.yaml`` with the defaults of
``urdf/modules/module_types.yaml``), and the class facts (rating, reflected rotor inertia, the
driver's nominal friction, the bench load) from ``urdf/modules/module_classes.yaml``. A new
assembly therefore needs no Python edit.

Module classes (thesis 2.2.2, 6.1, 5.4.1): ``large``, the 150 N·m base joint (Table 2-1
friction 36.3 / 36.2 N·m), and ``mrr2``, the compact MRR2 joint (Table 6-1 friction 15.0 /
19.6 N·m). ``module_classes.yaml`` gives the load estimate behind each rating.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import mrr_description

from mrr_model.friction import FrictionParams


@dataclass(frozen=True)
class ModuleSpec:
    """Static description of one CAN module (SI units).

    Attributes:
        name: module name, also its driver node's name.
        node_id: 7-bit CAN node id.
        module_type: hardware class (``large`` or ``mrr2``; a key of ``module_classes.yaml``).
        rated_torque: rated output torque, N·m.
        position_min: lower limit of the module's output, rad.
        position_max: upper limit, rad.
    """

    name: str
    node_id: int
    module_type: str
    rated_torque: float
    position_min: float
    position_max: float


@dataclass(frozen=True)
class ClassModel:
    """The model of one hardware class of module.

    Attributes:
        name: class name.
        rated_torque: rated output torque, N·m.
        rotor_inertia: motor inertia reflected to the output, J_m, kg·m².
        bench_load_inertia: link + load of the standalone module bench, J_l, kg·m².
        nominal_friction: the driver's nominal friction model (its belief, not the sim's truth).
    """

    name: str
    rated_torque: float
    rotor_inertia: float
    bench_load_inertia: float
    nominal_friction: FrictionParams


@cache
def module_classes() -> dict[str, ClassModel]:
    """Every hardware class of the description, by name."""
    return {
        name: ClassModel(
            name=name,
            rated_torque=c.rated_torque,
            rotor_inertia=c.rotor_inertia,
            bench_load_inertia=c.bench_load_inertia,
            nominal_friction=FrictionParams.from_dict(dict(c.nominal_friction)),
        )
        for name, c in mrr_description.module_classes().items()
    }


def module_class(name: str) -> ClassModel:
    """The hardware class ``name``.

    Raises:
        KeyError: no such class; the message lists the known ones.
    """
    classes = module_classes()
    if name not in classes:
        raise KeyError(f"unknown module class '{name}'; known: {', '.join(sorted(classes))}")
    return classes[name]


@cache
def module_table(assembly: str = mrr_description.DEFAULT_ASSEMBLY) -> dict[str, ModuleSpec]:
    """The CAN modules of ``assembly`` (a name or an assembly file), base to tip, by name.

    Raises:
        mrr_description.DescriptionError: the assembly is unknown or malformed.
    """
    arm = mrr_description.get_assembly(assembly)
    return {
        m.name: ModuleSpec(m.name, m.node_id, m.module_class, m.rated_torque, m.lower, m.upper)
        for m in arm.can_modules
    }
