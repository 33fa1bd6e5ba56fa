"""Write viewers/xpdcs.rbl, the Rerun layout of an xpdcs run log.

    python3 -m venv .venv && .venv/bin/pip install rerun-sdk
    .venv/bin/python tools/rerun_blueprint.py            # writes viewers/xpdcs.rbl
    rerun run.mcap viewers/xpdcs.rbl                      # a log, in this layout

The 3-D view shows the arm Rerun builds from the log's /robot_description, posed by /tf. The
plots read the protobuf messages of /joint_states as Rerun's MCAP importer decodes them (one
struct per message), through component mappings with selectors: the tracking error, position
against reference, the torques, the sample-to-motor delay per joint and each logical
channel's emulated latency per period (`latency_s`, in the order of the channel's metadata
`latency_channels`). A JSON log has none of that in Rerun: it decodes only protobuf and ROS 2
messages (README, Viewers).
"""

import sys
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb
from rerun.blueprint.encodings import ComponentSourceKind, VisualizerComponentMapping

# The application id Rerun gives a converted MCAP is the file's; a blueprint applies to the
# recordings of its application id, so the viewer is told to use this one for any log.
APPLICATION_ID = "xpdcs"


def field(topic_type: str, selector: str, names: str) -> rr.blueprint.visualizers.Visualizer:
    """A line per instance of `selector` (jq-like, e.g. `.error[]`) of each message."""
    return rr.SeriesLines(names=names).visualizer(
        mappings=[
            VisualizerComponentMapping(
                "Scalars:scalars",
                ComponentSourceKind.SourceComponent,
                source_component=f"{topic_type}:message",
                selector=selector,
            )
        ]
    )


def plot(name: str, topic: str, topic_type: str, series: list[tuple[str, str]]) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        name=name,
        origin=topic,
        overrides={topic: [field(topic_type, selector, label) for selector, label in series]},
    )


def blueprint() -> rrb.Blueprint:
    states = ("/joint_states", "xpdcs.JointStates")
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="arm", origin="/"),
            rrb.Vertical(
                plot("tracking error (rad)", *states, [(".error[]", "error")]),
                plot(
                    "position against reference (rad)",
                    *states,
                    [(".position[]", "position"), (".reference_position[]", "reference")],
                ),
                plot(
                    "torque (N m)",
                    *states,
                    [(".commanded_torque[]", "commanded"), (".applied_torque[]", "applied")],
                ),
                plot(
                    "sample to motor (s)",
                    *states,
                    [(".apply_delay_s[]", "apply delay")],
                ),
                plot(
                    "emulated latency per channel (s)",
                    *states,
                    [(".latency_s[]", "channel latency")],
                ),
            ),
            column_shares=[1, 1],
        ),
        rrb.TimePanel(state="collapsed"),
        collapse_panels=True,
    )


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent.parent / "viewers" / "xpdcs.rbl"
    blueprint().save(APPLICATION_ID, str(out))
    print(f"wrote {out} (rerun-sdk {rr.__version__})")


if __name__ == "__main__":
    main()
