#!/usr/bin/python3
"""The envelope suite (tools/sil --suite envelope, docs/results.md "Envelope") judged against the road.

Each generated road's tightest corner at 3, 5 and 7 m/s^2 (constant speed sqrt(a R_min)), noisy
GNSS and odometry, clean and under every drift shape pointed inward, outward and along the track
at that corner. Figures come from the harness: the drift injector's own offset (misses, false
alarms: docs/results.md) and the true reference point against the true road, never the
controller's estimate or projection.
clean   : no false alarm, no safe stop, under 1 m from the road.
drifts  : no miss (a step whose fix is more than 1.0 m or 5 deg off and not flagged); from 1 s
          after the drift ends the road error stays within 0.15 m of the clean run's worst (same
          road, acceleration and seed) unless the run ended in a safe stop, which is counted.
heading : 15 deg on the heading for 3 s with good positions: no safe stop, under 0.5 m from the road.
--table prints the markdown table of docs/results.md. Prints one line per failed check and a
closing 'N passed, N failed' line; exit 1 on any failure.
--gate met: judge only the part of the envelope the supervisor meets today (CTest sil_envelope,
a regression guard; docs/results.md lists what is not met): command limits everywhere; clean runs,
heading drifts, 3 m steps, random walks and outliers up to 5 m/s^2. Ramps are not gated. The other
checks are printed as 'open' and do not fail the run.
"""
import argparse
import collections
import json
import subprocess
import sys
import tempfile


def run_suite(sim, seeds, route_dir):
    cmd = [sim, "--suite", "envelope", "--json", "--route-dir", route_dir]
    if seeds:
        cmd += ["--seeds", str(seeds)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(out.stdout)["runs"]


def split_group(g):
    route, accel, case = g.split(" ")
    return route, accel, case


def gated(accel, case):
    a = float(accel[2:])
    if case in ("clean", "heading15", "heading-15", "walk0.05", "outlier") or case.startswith("step"):
        return a <= 5
    return False


def judge(runs, gate=None):
    checks = []
    clean = {}
    for r in runs:
        route, accel, case = split_group(r["group"])
        if case == "clean":
            clean[(route, accel, r["seed"])] = r["metrics"]
    rows = collections.OrderedDict()
    for r in runs:
        m = r["metrics"]
        route, accel, case = split_group(r["group"])
        name = f'{r["group"]} seed={r["seed"]}'
        # Every cell, gated or not: no odometry channel is blamed (the GNSS drifts are the fixes' fault).
        checks.append((m.get("odo_fault_steps", 0) == 0, f"{name}: odometry blamed ({m.get('odo_faults', 0):#x} from {m.get('odo_fault_first_s')} s)"))
        n0 = len(checks)
        row = rows.setdefault((route, accel, case), collections.Counter())
        row["runs"] += 1
        row["false_alarms"] += m["false_alarms"]
        row["misses"] += m["misses"]
        row["safe_stops"] += 1 if m["safe_stop_requested"] else 0
        row["max_road_m"] = max(row.get("max_road_m", 0), m["max_abs_road_err_m"])
        checks.append((m["command_limit_violations"] == 0, f"{name}: {m['command_limit_violations']} command-limit violations"))
        if case == "clean":
            checks.append((m["false_alarms"] == 0, f"{name}: {m['false_alarms']} false alarms on clean GNSS"))
            checks.append((not m["safe_stop_requested"], f"{name}: safe stop on clean GNSS"))
            checks.append((m["max_abs_road_err_m"] < 1.0, f"{name}: {m['max_abs_road_err_m']:.3f} m from the road"))
            if gate == "met" and not gated(accel, case):
                checks[n0 + 1:] = [(True, w) if ok else (None, w) for ok, w in checks[n0 + 1:]]
            continue
        checks.append((m["misses"] == 0, f"{name}: {m['misses']} steps beyond 1.0 m / 5 deg not flagged"))
        ref = clean.get((route, accel, r["seed"]))
        after = m["max_abs_road_err_after_drift_1s_m"]
        if case.startswith("heading"):
            checks.append((not m["safe_stop_requested"], f"{name}: safe stop on a heading-only drift"))
            checks.append((m["max_abs_road_err_m"] < 0.5, f"{name}: {m['max_abs_road_err_m']:.3f} m from the road (heading drift)"))
        if ref is not None and after is not None and not m["safe_stop_requested"]:
            excess = after - ref["max_abs_road_err_m"]
            row["after_excess_m"] = max(row.get("after_excess_m", -1e9), excess)
            checks.append((excess <= 0.15, f"{name}: {after:.3f} m from the road from 1 s after the drift, clean run {ref['max_abs_road_err_m']:.3f} m"))
        if gate == "met" and not gated(accel, case):
            checks[n0 + 1:] = [(True, w) if ok else (None, w) for ok, w in checks[n0 + 1:]]
    return checks, rows


def table(rows):
    lines = ["| road | a_y [m/s^2] | case | runs | false alarms | misses > 1 m | safe stops | max road err [m] | after drift + 1 s - clean [m] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for (route, accel, case), c in rows.items():
        ex = c.get("after_excess_m")
        lines.append(f"| {route} | {accel[2:]} | {case} | {c['runs']} | {c['false_alarms']} | {c['misses']} | {c['safe_stops']} | "
                     f"{c.get('max_road_m', 0):.3f} | {'-' if ex is None else f'{ex:+.3f}'} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim", help="lmpc_sim to run the suite with")
    ap.add_argument("--json", help="judge this suite output instead of running it")
    ap.add_argument("--seeds", type=int, default=0, help="noise seeds per case (0: the suite's 10)")
    ap.add_argument("--table", action="store_true")
    ap.add_argument("--gate", choices=["all", "met"], default="all")
    a = ap.parse_args()
    if a.json:
        with open(a.json) as f:
            runs = json.load(f)["runs"]
    else:
        with tempfile.TemporaryDirectory() as tmp:
            runs = run_suite(a.sim, a.seeds, tmp)
    checks, rows = judge(runs, a.gate)
    checks.append((len(runs) > 0, "the suite ran no run"))
    if a.table:
        print(table(rows))
    failed = [w for ok, w in checks if ok is False]
    opened = [w for ok, w in checks if ok is None]
    for w in failed:
        print("FAIL", w)
    for w in opened:
        print("open", w)
    passed = len(checks) - len(failed) - len(opened)
    print(f"{passed} passed, {len(failed)} failed" + (f", {len(opened)} open (not gated)" if opened else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
