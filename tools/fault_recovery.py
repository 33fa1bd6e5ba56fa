#!/usr/bin/env python3
"""When a joint recovers from a fault, read from a run's log exported to CSV.

    xpdcs sweep configs/faults.toml --logs --out /tmp/faults
    xpdcs export --csv /tmp/outage --topics /joint_states,/safety /tmp/faults/logs/16-nlct-*outage*.mcap
    python3 tools/fault_recovery.py /tmp/outage --from 5.0 --until 5.1

A joint's level is its largest |tracking error| over the `--window` seconds before the
fault; it has recovered at the first instant after the fault ends from which its error
stays within twice that level for `--hold` seconds. Prints, per joint, the level, the
largest error after the fault began, the recovery instant (or that it does not recover
before the run ends), and the monitors' actions from /safety.
"""
import argparse
import csv
import os
import sys


def joints(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"{path}: no messages")
    names = [rows[0][k] for k in sorted(k for k in rows[0] if k.startswith("name."))]
    times = [float(r["time_s"]) for r in rows]
    errors = {n: [abs(float(r[f"error.{i}"])) for r in rows] for i, n in enumerate(names)}
    return times, errors


def recovery(times, errors, start, end, window, hold):
    level = max((e for t, e in zip(times, errors) if start - window <= t < start), default=None)
    if level is None:
        sys.exit(f"no message in the {window} s before the fault at {start} s")
    since = None
    for t, e in zip(times, errors):
        if t < end:
            continue
        if e > 2 * level:
            since = None
        elif since is None:
            since = t
        if since is not None and t - since >= hold:
            return level, since
    return level, None


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("csv_dir", help="a directory `xpdcs export --csv` wrote")
    p.add_argument("--from", dest="start", type=float, required=True, help="the fault's start (s)")
    p.add_argument("--until", dest="end", type=float, required=True, help="the fault's end (s)")
    p.add_argument("--window", type=float, default=0.5, help="seconds before the fault that set the level")
    p.add_argument("--hold", type=float, default=0.5, help="seconds the error must stay within twice the level")
    a = p.parse_args()
    times, errors = joints(os.path.join(a.csv_dir, "joint_states.csv"))
    for name, errs in errors.items():
        level, at = recovery(times, errs, a.start, a.end, a.window, a.hold)
        peak = max(e for t, e in zip(times, errs) if t >= a.start)
        when = f"{at:.3f} s" if at is not None else f"not before the run ends ({times[-1]:.3f} s)"
        print(f"{name}: level {level:.3e} rad, largest after {a.start} s {peak:.3e} rad, recovered {when}")
    safety = os.path.join(a.csv_dir, "safety.csv")
    if os.path.exists(safety):
        with open(safety, newline="") as f:
            for r in csv.DictReader(f):
                print(f"{float(r['time_s']):.6f} s {r['node']} {r['joint']}: {r['event']} -> {r['action']}")


if __name__ == "__main__":
    main()
