"""``./mrr urdf``: the URDF of an assembly and the module table, from the description."""

from __future__ import annotations

import pinocchio as pin
from mrr_bringup.cli import main


def test_mrr_urdf_command(capsys, tmp_path):
    assert main(["urdf", "--assembly", "three_module"]) == 0
    out = capsys.readouterr().out
    assert pin.buildModelFromXML(out).nq == 3
    assert main(["urdf", "--assembly", "no_such_arm"]) == 1
    err = capsys.readouterr().err
    assert "unknown assembly 'no_such_arm'" in err and "thesis_arm" in err
    assert main(["urdf", "--modules"]) == 0
    table = capsys.readouterr().out
    assert "wrist_m1" in table and "node_id=4" in table
    target = tmp_path / "arm.urdf"
    assert main(["urdf", "-o", str(target)]) == 0
    assert pin.buildModelFromXML(target.read_text()).nq == 6
