#!/usr/bin/python3
"""Runs one SIL suite through lmpc_sim --json and checks it against the issues' figures.

core   : kinematic plant, MPC. No drift: max |e_lat| <= 0.10 m, every QP solved. Paper drift:
         window mean above 0.5 m (the drift must hurt a plain MPC). No command-limit violation.
paper  : dynamic plant, paper drift. lmpc at or below the paper's LMPC figure per cell and max
         heading error under 4 deg, except the cells in KNOWN_GAPS (reported as GAP lines, not
         failures; they must still stay bounded); lmpc below mpc in every cell; mpc above 0.5 m in
         every cell (the drift must really hurt it); lmpc back under 0.10 m from 2 s after the
         drift; no false alarm, no miss, no violation. GNSS and e_lat at the CG (tools/sil default).
noise  : 20 seeds per speed and path, no drift: zero false alarms for lmpc.
drifts : every drift shape: zero misses and no violation for lmpc, no lock-out after it ends:
         from 2 s after the drift |e_lat| is under 0.10 m.
Prints one line per failed check and a closing 'N passed, N failed' line.
"""
import argparse
import json
import subprocess
import sys

PAPER_LMPC = {("dlc", 30): 0.0303, ("dlc", 40): 0.0825, ("dlc", 50): 0.0159,
              ("sine", 30): 0.0557, ("sine", 40): 0.0938, ("sine", 50): 0.1903}
# Cells where the product does not (yet) reach the paper's CarSim figure on plant (2).
KNOWN_GAPS = set()
# (drift, path, km/h) of drift runs where the product is marginal on plant (2): recovery slower
# than 2 s or a miss. Reported as GAP lines, bounded, not yet met. None at present.
KNOWN_RECOVERY_GAPS = set()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim", required=True)
    ap.add_argument("--suite", required=True)
    a = ap.parse_args()
    out = subprocess.run([a.sim, "--suite", a.suite, "--json"], check=True, capture_output=True, text=True)
    runs = json.loads(out.stdout)["runs"]
    checks = []
    gaps = []

    def check(ok, what):
        checks.append((bool(ok), what))

    for r in runs:
        m, key = r["metrics"], (r["path"], int(round(r["speed_kmh"])))
        name = f'{r["path"]} {key[1]} km/h {r["controller"]} {r["plant"]} drift={r["drift"]} seed={r["seed"]}'
        check(m["command_limit_violations"] == 0, f"{name}: {m['command_limit_violations']} command-limit violations")
        if a.suite == "core":
            if r["drift"] == "none":
                check(m["max_abs_lat_m"] <= 0.10, f"{name}: max |e_lat| {m['max_abs_lat_m']:.4f} > 0.10 m")
                check(set(m["qp_status"]) == {"solved"}, f"{name}: QP status {m['qp_status']}")
            else:
                check(m["mean_abs_lat_window_m"] > 0.5, f"{name}: window mean {m['mean_abs_lat_window_m']:.4f} <= 0.5 m")
        if a.suite == "paper" and r["controller"] == "mpc":
            check(m["mean_abs_lat_window_m"] > 0.5,
                  f"{name}: plain MPC window mean {m['mean_abs_lat_window_m']:.4f} <= 0.5 m (the drift must hurt it)")
        if r["controller"] != "lmpc":
            continue
        if a.suite == "paper":
            bar = PAPER_LMPC[key]
            meets = m["mean_abs_lat_window_m"] <= bar and m["max_abs_heading_err_deg"] < 4
            if key in KNOWN_GAPS:
                check(m["mean_abs_lat_window_m"] < 1.0, f"{name}: known gap grew past 1 m")
                if not meets:
                    gaps.append(f"{name}: window mean {m['mean_abs_lat_window_m']:.4f} m (paper {bar})")
            else:
                check(meets, f"{name}: window mean {m['mean_abs_lat_window_m']:.4f} m (paper {bar}) "
                             f"max heading {m['max_abs_heading_err_deg']:.2f} deg")
            mpc = [x for x in runs if x["controller"] == "mpc" and x["path"] == r["path"]
                   and int(round(x["speed_kmh"])) == key[1]][0]
            check(m["mean_abs_lat_window_m"] < mpc["metrics"]["mean_abs_lat_window_m"], f"{name}: not better than mpc")
        if a.suite in ("paper", "noise"):
            check(m["false_alarms"] == 0, f"{name}: {m['false_alarms']} false alarms")
        if a.suite in ("paper", "drifts"):
            after = m["max_abs_lat_after_drift_m"]
            bar = 0.10
            back = after is not None and after < bar
            if (r["drift"],) + key in KNOWN_RECOVERY_GAPS:
                check(after is not None and after < 1.0, f"{name}: known gap grew: {after} m after the drift")
                if m["misses"] or not back:
                    gaps.append(f"{name}: {m['misses']} misses, {after:.3f} m from 2 s after the drift")
            else:
                check(m["misses"] == 0, f"{name}: {m['misses']} misses")
                check(back, f"{name}: |e_lat| {after} m from 2 s after the drift, bar {bar:.3f} m (lock-out?)")
    failed = [w for ok, w in checks if not ok]
    for w in gaps:
        print("GAP", w)
    for w in failed:
        print("FAIL", w)
    print(f"{len(checks) - len(failed)} passed, {len(failed)} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
