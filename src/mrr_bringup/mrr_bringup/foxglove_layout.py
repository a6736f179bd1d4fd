"""The Foxglove layout of the view (``doc/foxglove_layout.json``), built with the SDK's layouts.

A 3D scene (the URDF from ``/robot_description`` placed by the ``/mrr/tf`` transforms, the
wrench arrow, fixed frame ``world``), plots of the door angle and of the knob force along and
across the pull, the mode table, the stage and diagnostics. The same topics are in the live view
(``mrr view``) and in the demo's bags, so the layout serves both.

Regenerate: ``./mrr exec -- python -m mrr_bringup.foxglove_layout doc/foxglove_layout.json``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import foxglove.layouts as fl

from mrr_bringup import foxglove_bridge as fb

#: The channels a Foxglove app with this layout subscribes to (the 3D panel takes every
#: transform and scene channel).
LAYOUT_TOPICS = (
    "/robot_description",
    fb.TF_TOPIC,
    fb.TF_STATIC_TOPIC,
    fb.WRENCH_ARROW_TOPIC,
    "/sim/door",
    "/mrr/supervisor/door_estimate",
    "/mrr/supervisor/wrench_command",
    fb.KNOB_FORCE_TOPIC,
    fb.MODES_TOPIC,
    "/mrr/supervisor/stage",
    "/diagnostics",
)


def layout() -> fl.Layout:
    """The layout."""
    scene = fl.ThreeDeePanel(
        title="Arm, cart and door",
        config=fl.ThreeDeeConfig(
            follow_tf="world",
            fixed_frame="world",
            layers={
                "grid": fl.BaseRendererGridLayerSettings(),
                "urdf": fl.BaseRendererUrdfLayerSettings(
                    source_type="topic", topic="/robot_description", control_mode="transforms"
                ),
            },
        ),
    )
    door = fl.PlotPanel(
        title="Door angle (rad)",
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value="/sim/door.angle", label="door (sim)"),
                fl.PlotSeries(value="/mrr/supervisor/door_estimate.angle", label="estimate"),
            ]
        ),
    )
    force = fl.PlotPanel(
        title="Knob force (N)",
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=f"{fb.KNOB_FORCE_TOPIC}.along_pull_n", label="along the pull"),
                fl.PlotSeries(value=f"{fb.KNOB_FORCE_TOPIC}.internal_n", label="internal"),
                fl.PlotSeries(
                    value="/mrr/supervisor/wrench_command.wrench.force.y", label="commanded f_y"
                ),
            ]
        ),
    )
    modes = fl.TablePanel(
        title="Working modes", config=fl.TableConfig(topic_path=f"{fb.MODES_TOPIC}.modes")
    )
    stage = fl.RawMessagesPanel(
        title="Stage", config=fl.RawMessagesConfig(topic_path="/mrr/supervisor/stage.data")
    )
    diagnostics = fl.DiagnosticsSummaryPanel(title="Diagnostics")
    side = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(proportion=1, content=door),
            fl.SplitItem(proportion=1, content=force),
            fl.SplitItem(proportion=1, content=modes),
        ],
    )
    bottom = fl.SplitContainer(
        direction="row",
        items=[
            fl.SplitItem(proportion=1, content=stage),
            fl.SplitItem(proportion=2, content=diagnostics),
        ],
    )
    left = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(proportion=3, content=scene),
            fl.SplitItem(proportion=1, content=bottom),
        ],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[
                fl.SplitItem(proportion=3, content=left),
                fl.SplitItem(proportion=2, content=side),
            ],
        )
    )


def layout_json() -> str:
    """The layout as the JSON file the Foxglove app imports (indented)."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


if __name__ == "__main__":
    Path(sys.argv[1] if len(sys.argv) > 1 else "doc/foxglove_layout.json").write_text(layout_json())
