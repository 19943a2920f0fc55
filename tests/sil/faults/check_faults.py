#!/usr/bin/python3
"""Runs tools/sil --suite faults (lmpc_sim --suite faults --json) and checks every run.

Fails on a command-limit violation, on a reaction that differs from the expected one of the
fault table (tools/sim/faults.cpp kFaultCases, docs/faults.md) and on a missing run (every case
on dlc and sine at 30 and 50 km/h). With --bus IFNAME (e.g. vcan0, lmpc-ecu as a process) the
suite runs the faults that travel on the bus there, and again over the in-process loopback bus:
every metric of every run must be equal in both (the same firmware loop, the same lockstep rule),
the overrun and QP-cap cases are reported as not injected. Wall time is printed, never judged.
A run in KNOWN_UNMATCHED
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
    ap.add_argument("--bus", default="loopback")
    a = ap.parse_args()
    t0 = time.monotonic()
    out = subprocess.run([a.sim, "--suite", "faults", "--json", "--bus", a.bus], check=True, capture_output=True,
                         text=True)
    elapsed = time.monotonic() - t0
    doc = json.loads(out.stdout)
    runs = doc["runs"]
    checks = []

    def check(ok, what):
        checks.append((bool(ok), what))

    if a.bus != "loopback":
        ref = json.loads(subprocess.run([a.sim, "--suite", "faults", "--json", "--bus", "loopback"], check=True,
                                        capture_output=True, text=True).stdout)["runs"]
        by_key = {(r["fault"], r["path"], r["speed_kmh"]): r for r in ref}
        differ = 0
        for r in runs:
            q = by_key.get((r["fault"], r["path"], r["speed_kmh"]))
            same = q is not None and r["metrics"] == q["metrics"] and r["observed_reaction"] == q["observed_reaction"]
            if not same:
                differ += 1
                if q is None:
                    print(f"     {r['fault']} {r['path']} {r['speed_kmh']}: no loopback run")
                else:
                    diff = {k: (v, q["metrics"].get(k)) for k, v in r["metrics"].items() if q["metrics"].get(k) != v}
                    print(f"     {r['fault']} {r['path']} {r['speed_kmh']}: {a.bus} vs loopback {diff}")
        check(differ == 0, f"{len(runs)} runs over {a.bus} equal the loopback runs, every metric ({differ} differ)")

    faults = sorted({r["fault"] for r in runs})
    for f in faults:
        for p in ("dlc", "sine"):
            for v in (30, 50):
                n = sum(1 for r in runs if r["fault"] == f and r["path"] == p and round(r["speed_kmh"]) == v)
                check(n == 1, f"{f} {p} {v} km/h: {n} runs, expected 1")
    if a.bus != "loopback":
        check(not {"overrun", "qp-iteration-cap"} & set(faults), "in-process-only faults were not run over the bus")
        check(len(faults) >= 18, f"{len(faults)} fault cases over {a.bus}, expected every bus-level one")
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
    if a.bus == "loopback":
        cap_hits = sum(r["metrics"]["loop_counters"]["qp_not_solved"] for r in runs if r["fault"] == "qp-iteration-cap")
        check(cap_hits > 0, "qp-iteration-cap: the tiny cap was never hit, the case tests nothing")
    for ok, what in checks:
        if not ok:
            print("FAIL", what)
    failed = sum(1 for ok, _ in checks if not ok)
    ni = ", ".join(n["fault"] for n in doc.get("not_injected", []))
    print(f"{len(runs)} runs, {len(faults)} faults over {a.bus}, {elapsed:.1f} s" + (f"; not injected: {ni}" if ni else ""))
    print(f"{len(checks) - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
