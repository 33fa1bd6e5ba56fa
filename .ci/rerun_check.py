"""Open an xpdcs run log with Rerun itself (the rerun-sdk wheel: its CLI and its Python SDK).

1. `rerun mcap check --full` reports every channel of the log as ok;
2. `rerun mcap convert` imports it with Rerun's own MCAP importer (its protobuf, foxglove and
   URDF decoders);
3. the recording, read back with the SDK, has the arm and its motion: the URDF's link
   geometry (the loader found /robot_description), /tf transforms that move, and
   /joint_states whose `error` decodes as finite numbers, one per joint, in every message,
   and whose `latency_s` has a positive latency, in every period after the first;
4. the same log converted without its /robot_description must fail step 3: the check can
   fail, and it fails for the right reason.

usage: python check.py RUN.mcap RUN.json   (RUN.json: `xpdcs run --json`, for the counts)
"""

import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

from rerun.chunk import RrdReader

RERUN = str(Path(sys.executable).parent / "rerun")


def rerun(*args: str) -> str:
    done = subprocess.run([RERUN, *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"rerun {' '.join(args)} exited {done.returncode}:\n{done.stderr[-2000:]}")
    return done.stdout


def mcap_check(log: str, topics: list[str]) -> None:
    report = rerun("mcap", "check", "--full", log)
    status = {}
    for line in report.splitlines():
        cells = line.split()
        if len(cells) >= 4 and cells[-2].startswith("/"):
            status[cells[-2]] = cells[0]
    missing = [t for t in topics if t not in status]
    bad = {t: s for t, s in status.items() if s != "ok"}
    assert not missing and not bad, f"rerun mcap check: missing {missing}, not ok {bad}\n{report}"


def problems(rrd: Path, joint_states: int) -> list[str]:
    """What the recording lacks of the arm and its motion (empty when all is there)."""
    geometry: set[str] = set()
    rotations: dict[str, set[tuple[float, ...]]] = {}
    errors: list[list[float]] = []
    latencies: list[list[float]] = []
    for chunk in RrdReader(rrd).store().stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        path = chunk.entity_path
        if "/visual_geometries/" in path and any(
            n.startswith(("Boxes3D:", "Cylinders3D:", "Spheres3D:", "Mesh3D:", "Asset3D:")) for n in names
        ):
            geometry.add(path)
        if path == "/tf" and "Transform3D:quaternion" in names:
            frames = batch.column("Transform3D:child_frame").to_pylist()
            quaternions = batch.column("Transform3D:quaternion").to_pylist()
            for frame, q in zip(frames, quaternions):
                for f, r in zip(frame or [], q or []):
                    rotations.setdefault(f, set()).add(tuple(round(x, 9) for x in r))
        if path == "/joint_states" and "xpdcs.JointStates:message" in names:
            for row in batch.column("xpdcs.JointStates:message").to_pylist():
                errors.extend(m["error"] for m in row)
                latencies.extend(m["latency_s"] for m in row)
    found = []
    if not geometry:
        found.append("no URDF link geometry (Rerun's URDF loader found no /robot_description)")
    if not any(len(r) > 1 for r in rotations.values()):
        found.append(f"no /tf transform moves ({ {f: len(r) for f, r in rotations.items()} })")
    if len(errors) != joint_states:
        found.append(f"{len(errors)} /joint_states messages decoded, the log has {joint_states}")
    joints = {len(e) for e in errors}
    if len(joints) != 1 or not all(math.isfinite(x) for e in errors for x in e):
        found.append(f"/joint_states.error is not a finite number per joint in every message ({joints})")
    # The first sample ends no period; each later one ends a period with deliveries.
    quiet = [i for i, l in enumerate(latencies[1:], 1) if not any(x is not None and x > 0 for x in l)]
    if not latencies or quiet:
        found.append(f"/joint_states.latency_s has no positive latency in {len(quiet)} periods")
    return found


def main(log: str, run_json: str) -> None:
    counts = json.load(open(run_json))["log_messages"]
    mcap_check(log, sorted(counts))
    with tempfile.TemporaryDirectory() as scratch:
        whole = Path(scratch) / "run.rrd"
        rerun("mcap", "convert", log, "-o", str(whole))
        found = problems(whole, counts["/joint_states"])
        assert not found, f"Rerun's recording of {log}: " + "; ".join(found)
        bare = Path(scratch) / "no-description.rrd"
        rerun("mcap", "convert", log, "-n", "^/robot_description$", "-o", str(bare))
        without = problems(bare, counts["/joint_states"])
        assert without and "URDF" in without[0], f"without /robot_description the check passed: {without}"
    print(
        f"rerun: {log} checked, imported and read back: the arm's geometry, moving /tf, "
        f"{counts['/joint_states']} /joint_states with numeric errors and latencies; without /robot_description: "
        f"'{without[0]}'"
    )


if __name__ == "__main__":
    main(*sys.argv[1:])
