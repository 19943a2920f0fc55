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
odolies: odometry lying in range from T0 with good GNSS (wheel speed 2x and 0, yaw rate stuck at
         0 and 0.3 rad/s, steering angle stuck at 0.2 rad): the lie's own channel flagged and no
         other, within 1 s of the lie becoming visible (sim/sensors.hpp odometryLieVisible), none
         before T0; max distance from the road under 0.5 m; no safe stop (the documented reaction
         is continued tracking on GNSS, docs/supervisor.md "Odometry plausibility").
Every suite: no lmpc run without an injected odometry lie reports an odometry fault (GNSS drifts
are never blamed on the odometry, noise never flags).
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
# Channel bit (lmpc::odometry_fault) each odometry lie of the odolies suite must set.
LIE_BITS = {"speed-scale": 1, "speed": 1, "yaw": 2, "steer": 4}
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
        lie = r.get("odo_lie", "none")
        if lie == "none":
            check(m["odo_fault_steps"] == 0,
                  f"{name}: odometry blamed without a lie ({m['odo_faults']:#x} from {m['odo_fault_first_s']} s)")
        if a.suite == "odolies":
            name += f" odo-lie={lie}"
            want = LIE_BITS[lie.split(":")[0]]
            first, vis, t0 = m["odo_fault_first_s"], m["odo_lie_visible_s"], m["odo_lie_t0_s"]
            check(m["odo_faults"] == want, f"{name}: channels {m['odo_faults']:#x}, expected {want:#x}")
            check(first is not None and vis is not None and t0 <= first <= vis + 1.0 + 1e-9,
                  f"{name}: flagged at {first} s, lie from {t0} s, visible from {vis} s (bar: within 1 s)")
            check(m["max_abs_road_err_m"] < 0.5, f"{name}: {m['max_abs_road_err_m']:.3f} m from the road (bar 0.5 m)")
            check(not m["safe_stop_requested"], f"{name}: safe stop (documented: continued tracking on GNSS)")
            print(f"{name}: flagged {first - t0 if first is not None else float('nan'):.1f} s after T0 "
                  f"({first - vis if first is not None and vis is not None else float('nan'):.1f} s after visible), "
                  f"max road error {m['max_abs_road_err_m']:.3f} m, dead reckoning max {m['dead_reckoning_max_s']:.1f} s")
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
