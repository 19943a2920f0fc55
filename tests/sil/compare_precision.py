#!/usr/bin/env python3
"""Single against double precision, run by run, over SIL suites (docs/qp.md "Float against double").

usage: tests/sil/compare_precision.py [--double SIM] [--float SIM] [--suite S ...] [--max-diff-m D]
                                     [--controllers lmpc,...]

Runs each suite with both builds of lmpc_sim (default build/host-release and build/host-float)
and pairs the runs by their position in the suite's --json output (the same specs in the same
order). Per suite: the largest difference of max |e_lat| and of the largest road error (both
taken by the harness against its own geometry), and how many runs differ in false alarms, safe
stops or route completion. --max-diff-m: exit 1 when a max |e_lat| difference exceeds it.
"""
import argparse
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def runs(sim, suite):
    out = subprocess.run([sim, "--suite", suite, "--json"], check=True, capture_output=True, text=True).stdout
    return json.loads(out)["runs"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--double", default=os.path.join(ROOT, "build/host-release/tools/sim/lmpc_sim"))
    ap.add_argument("--float", dest="single", default=os.path.join(ROOT, "build/host-float/tools/sim/lmpc_sim"))
    ap.add_argument("--suite", nargs="+", default=["paper", "noise", "drifts"])
    ap.add_argument("--max-diff-m", type=float)
    ap.add_argument("--controllers", default="lmpc",
                    help="comma-separated controllers compared (default: the product's; the comparison"
                         " methods lose the path under drift, where any rounding moves metres)")
    a = ap.parse_args()
    worst_all = 0.0
    for suite in a.suite:
        d, f = runs(a.double, suite), runs(a.single, suite)
        if len(d) != len(f):
            sys.exit("compare_precision: %s: %d runs in double, %d in float" % (suite, len(d), len(f)))
        worst, worst_at, road, events = 0.0, "", 0.0, 0
        wanted = a.controllers.split(",")
        pairs = [(rd, rf) for rd, rf in zip(d, f) if rd["controller"] in wanted]
        for rd, rf in pairs:
            md, mf = rd["metrics"], rf["metrics"]
            diff = abs(md["max_abs_lat_m"] - mf["max_abs_lat_m"])
            if diff > worst:
                worst = diff
                worst_at = "%s %s km/h %s drift=%s seed=%s" % (rd["path"], rd["speed_kmh"], rd["controller"],
                                                              rd["drift"], rd["seed"])
            road = max(road, abs(md.get("max_abs_road_err_m", 0) - mf.get("max_abs_road_err_m", 0)))
            if (md["false_alarms"] != mf["false_alarms"] or md["safe_stop_requested"] != mf["safe_stop_requested"]
                    or md.get("route_completed") != mf.get("route_completed")):
                events += 1
        worst_all = max(worst_all, worst)
        print("%-8s %4d runs: max |e_lat| differs by at most %.4f m (%s); road error by %.4f m; "
              "%d runs differ in false alarms, safe stops or completion" % (suite, len(pairs), worst, worst_at, road, events))
    if a.max_diff_m is not None and worst_all > a.max_diff_m:
        print("compare_precision: FAIL: %.4f m > %.4f m" % (worst_all, a.max_diff_m))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
