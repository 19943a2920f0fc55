#!/usr/bin/python3
"""The default in-process SIL run is the firmware loop over the loopback bus.

Runs each case twice, `lmpc_sim ARGS` and `lmpc_sim ARGS --bus loopback`, and requires the two
outputs to be the same to the letter: the JSON of every run (every metric, every field), the
per-step CSV of every run (--out) and the candump log of every frame (--candump), leaving out only
what is wall time (the step_time fields, the log's CLOCK_REALTIME stamps, and ControllerStatus's
StepTime with the CRC over it). Cases: the paper
suite, the drift suite, the odometry-lie suite, and a 20 ms lane change with noise. Exit status 1
on any difference; prints one line per case.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile

CASES = {
    "paper": ["--suite", "paper"],
    "drifts": ["--suite", "drifts"],
    "odolies": ["--suite", "odolies"],
    "dlc 20 ms noise": ["--path", "dlc", "--controller", "lmpc", "--speed-kmh", "50", "--period-ms", "20",
                        "--noise", "--seed", "4"],
}


def strip_wall(x):
    """The JSON value without its wall-time fields."""
    if isinstance(x, dict):
        return {k: strip_wall(v) for k, v in x.items() if not k.startswith("step_time")}
    if isinstance(x, list):
        return [strip_wall(v) for v in x]
    return x


def read_csvs(d):
    out = {}
    for name in sorted(os.listdir(d)):
        if not name.endswith(".csv"):
            continue
        with open(os.path.join(d, name)) as f:
            rows = list(csv.DictReader(f))
        for r in rows:
            r.pop("step_time_us", None)
        out[name] = rows
    return out


CONTROLLER_STATUS = "300"  # its CRC (byte 0) and StepTime (bytes 6-7) carry the step's wall time


def read_log(path):
    """candump -L lines without their time stamps, ControllerStatus without CRC and StepTime."""
    out = []
    if not os.path.exists(path):
        return None  # nothing was sent: no loop ran
    with open(path) as f:
        for line in f:
            if not line.strip():
                continue
            frame = line.split()[2]
            can_id, data = frame.split("#")
            if can_id == CONTROLLER_STATUS:
                data = "--" + data[2:12] + "----"
            out.append(can_id + "#" + data)
    return out


def run(sim, args, work, tag):
    d = os.path.join(work, tag)
    os.makedirs(d)
    log = os.path.join(work, tag + ".candump")
    p = subprocess.run([sim] + args + ["--json", "--out", d, "--candump", log], capture_output=True, text=True)
    if p.returncode != 0:
        return None, f"exit {p.returncode}: {p.stderr.strip()[-400:]}"
    return (strip_wall(json.loads(p.stdout)), read_csvs(d), read_log(log)), ""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", required=True)
    a = ap.parse_args()
    failed = 0
    with tempfile.TemporaryDirectory(prefix="lmpc-default-loop-") as work:
        for i, (name, args) in enumerate(CASES.items()):
            default, e1 = run(a.sim, args, work, f"{i}-default")
            loop, e2 = run(a.sim, args + ["--bus", "loopback"], work, f"{i}-loopback")
            if default is None or loop is None:
                print(f"FAIL {name}: {e1 or e2}")
                failed += 1
                continue
            js, csvs, log = default
            diffs = []
            if js != loop[0]:
                diffs.append("JSON")
            if csvs != loop[1]:
                diffs.append("per-step CSV")
            if log is not None and loop[2] is not None and log != loop[2]:
                diffs.append("candump log")
            steps = sum(r["metrics"]["steps"] for r in js["runs"])
            if log is None or loop[2] is None:
                diffs.append("candump log (not written)")
            if diffs or not js["runs"] or not log:
                print(f"FAIL {name}: default and --bus loopback differ in: {', '.join(diffs) or 'nothing ran'}")
                failed += 1
            else:
                print(f"ok   {name}: {len(js['runs'])} runs, {steps} steps, {len(log)} frames: "
                      f"JSON, CSV and candump log equal")
    print(f"{len(CASES) - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
