#!/usr/bin/python3
"""Runs tools/sil --suite faults (lmpc_sim --suite faults --json) and checks every run.

Fails on a command-limit violation, on a reaction that differs from the expected one of the
fault table (tools/sim/faults.cpp kFaultCases, docs/faults.md), on a missing run (every case on
dlc and sine at 30 and 50 km/h) and on a suite slower than --max-seconds. A run in KNOWN_UNMATCHED
must show exactly the recorded reaction: it is reported as a GAP line, not a failure, and fails
again if it changes (fixed: remove the entry; worse: a failure).
Prints one line per failed check and a closing 'N passed, N failed' line.
"""
import argparse
import json
import subprocess
import sys
import time

# (fault, path, km/h) -> observed reaction, with the reason (docs/faults.md "Findings"). Empty:
# delay-120ms on dlc 50 km/h is re-acquired since the sample-age heading bound (docs/supervisor.md).
KNOWN_UNMATCHED = {}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim", required=True)
    ap.add_argument("--max-seconds", type=float, default=60)
    a = ap.parse_args()
    t0 = time.monotonic()
    out = subprocess.run([a.sim, "--suite", "faults", "--json"], check=True, capture_output=True, text=True)
    elapsed = time.monotonic() - t0
    doc = json.loads(out.stdout)
    runs = doc["runs"]
    checks = []

    def check(ok, what):
        checks.append((bool(ok), what))

    faults = sorted({r["fault"] for r in runs})
    for f in faults:
        for p in ("dlc", "sine"):
            for v in (30, 50):
                n = sum(1 for r in runs if r["fault"] == f and r["path"] == p and round(r["speed_kmh"]) == v)
                check(n == 1, f"{f} {p} {v} km/h: {n} runs, expected 1")
    for r in runs:
        m = r["metrics"]
        key = (r["fault"], r["path"], int(round(r["speed_kmh"])))
        name = f"{key[0]} {key[1]} {key[2]} km/h"
        check(m["command_limit_violations"] == 0, f"{name}: {m['command_limit_violations']} command-limit violations")
        if key in KNOWN_UNMATCHED and not r["reaction_matched"]:
            seen, why = KNOWN_UNMATCHED[key]
            check(r["observed_reaction"] == seen,
                  f"{name}: known gap changed: observed {r['observed_reaction']}, recorded {seen}")
            print(f"GAP {name}: expected {r['expected_reaction']}, observed {r['observed_reaction']} ({why})")
            continue
        check(r["reaction_matched"],
              f"{name}: expected {r['expected_reaction']}, observed {r['observed_reaction']}, "
              f"recovery {m['recovery_s']}")
        if r["expected_reaction"] == "safe stop":
            check(m["recovery_s"] is None, f"{name}: a latched safe stop has no recovery time")
    cap_hits = sum(r["metrics"]["loop_counters"]["qp_not_solved"] for r in runs if r["fault"] == "qp-iteration-cap")
    check(cap_hits > 0, "qp-iteration-cap: the tiny cap was never hit, the case tests nothing")
    check(elapsed <= a.max_seconds, f"suite took {elapsed:.1f} s (limit {a.max_seconds:.0f} s)")
    for ok, what in checks:
        if not ok:
            print("FAIL", what)
    failed = sum(1 for ok, _ in checks if not ok)
    print(f"{len(runs)} runs, {len(faults)} faults, {elapsed:.1f} s; not injected: "
          + ", ".join(n["fault"] for n in doc.get("not_injected", [])))
    print(f"{len(checks) - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
