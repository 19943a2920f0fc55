#!/usr/bin/python3
"""The routes suite (tools/sil --suite routes, docs/routes.md) judged against the road.

Every figure comes from the harness's road metric (the true reference point against the file's
own polyline), never from the controller.
lap     : generated closed circuits, 2 laps, --noise, curvature profile (4 m/s^2, 60 km/h):
          every run under 0.5 m from the road, both laps counted, no safe stop, no false alarm,
          no command-limit violation.
end     : open sections: the car ends at rest within 1 m of the last point, the controller
          reports RouteComplete, under 0.3 m from the road.
spacing : one road as 0.1 m rounded to cm, 1 m, 5 m, 10 m, BOM + CRLF and 4 columns: maximum road
          errors within 0.15 m of each other and under 0.4 m.
files   : decimal commas and degrees are refused by tools/sil and `lmpc-ecu --check` (exit 2,
          the line named); a 7 km lap at 1 m spacing is accepted by both.
bus     : an open section driven to its end by the firmware loop over the loopback bus equals the
          in-process run with the CAN rounding, every metric.
Prints one line per failed check and a closing 'N passed, N failed' line.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile


def run_suite(sim, seeds, route_dir):
    cmd = [sim, "--suite", "routes", "--json", "--route-dir", route_dir]
    if seeds:
        cmd += ["--seeds", str(seeds)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(out.stdout)["runs"]


def write(path, text, bom=False):
    with open(path, "wb") as f:
        if bom:
            f.write(b"\xef\xbb\xbf")
        f.write(text.encode())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim", required=True)
    ap.add_argument("--ecu", required=True)
    ap.add_argument("--seeds", type=int, default=0, help="noise seeds per case (0: the suite's 20)")
    a = ap.parse_args()
    checks = []

    def check(ok, what):
        checks.append((bool(ok), what))

    with tempfile.TemporaryDirectory() as tmp:
        runs = run_suite(a.sim, a.seeds, tmp)
        check(len(runs) > 0, "the suite ran no run")
        spacing = []
        for r in runs:
            m, g = r["metrics"], r["group"]
            name = f'{g} {os.path.basename(r["path"])} seed={r["seed"]}'
            check(m["command_limit_violations"] == 0, f"{name}: {m['command_limit_violations']} limit violations")
            check(not m["left_road"], f"{name}: left the road ({m['max_abs_road_err_m']:.2f} m)")
            check(not m["safe_stop_requested"], f"{name}: safe stop")
            check(m["false_alarms"] == 0, f"{name}: {m['false_alarms']} false alarms")
            check(m.get("odo_fault_steps", 0) == 0, f"{name}: odometry blamed ({m.get('odo_faults', 0):#x} from {m.get('odo_fault_first_s')} s)")
            if g.startswith("lap"):
                check(m["closed_route"], f"{name}: not read as a lap")
                check(m["max_abs_road_err_m"] < 0.5, f"{name}: max road error {m['max_abs_road_err_m']:.3f} m >= 0.5")
                check(m["laps"] >= 2, f"{name}: {m['laps']} laps counted, progress {m['progress_m']:.0f} m")
            if g.startswith("end") or g.startswith("spacing"):
                check(m["route_completed"], f"{name}: not at rest at the end (gap {m['end_gap_m']:.2f} m, "
                                            f"speed {m['final_speed_mps']:.2f} m/s)")
                check(m["route_end_reported"], f"{name}: the controller did not report the route's end")
                check(m["end_gap_m"] <= 1.0, f"{name}: stopped {m['end_gap_m']:.2f} m from the last point")
            if g.startswith("end"):
                check(m["max_abs_road_err_m"] < 0.3, f"{name}: max road error {m['max_abs_road_err_m']:.3f} m >= 0.3")
            if g.startswith("spacing"):
                spacing.append((name, m["max_abs_road_err_m"]))
                check(m["max_abs_road_err_m"] < 0.4, f"{name}: max road error {m['max_abs_road_err_m']:.3f} m >= 0.4")
        if spacing:
            errs = [e for _, e in spacing]
            check(max(errs) - min(errs) <= 0.15, f"spacing: max road errors spread {max(errs) - min(errs):.3f} m > 0.15 "
                                                 f"({', '.join(f'{n}: {e:.3f}' for n, e in spacing)})")

        # The firmware loop behind the loopback bus equals the controller alone (--direct) with the
        # CAN rounding on an open route to its end (the end state travels in the Heartbeat).
        ends = [r for r in runs if r["group"].startswith("end")]
        if ends:
            r0 = ends[0]
            base = [a.sim, "--path", r0["path"], "--road", r0["road"], "--controller", "lmpc", "--noise", "--seed",
                    str(r0["seed"]), "--speed-profile", "curvature", "--lat-accel-max", "4", "--speed-kmh", "60",
                    "--duration", "400", "--drift", "none", "--json"]
            got = {}
            for mode in (["--direct", "--quantize", "can"], ["--bus", "loopback"]):
                out = subprocess.run(base + mode, capture_output=True, text=True)
                got[mode[0]] = json.loads(out.stdout)["runs"][0]["metrics"] if out.returncode == 0 else None
            q, b = got["--direct"], got["--bus"]
            same = q is not None and b is not None and all(
                q[k] == b[k] for k in q if not k.startswith(("step_time", "steer_offset_")))  # lmpc-ecu: no estimate on CAN
            check(same, f"route end over the loopback bus differs from --direct --quantize can: {q} vs {b}")

        # Files as users write them: refused with the line, or accepted, by both programs alike.
        comma = os.path.join(tmp, "comma.csv")
        write(comma, "x_m;y_m\n0;0\n76,152;832,192\n")
        deg = os.path.join(tmp, "degrees.csv")
        write(deg, "".join(f"{48.137 + 4.5e-5 * i:.7f},{11.575 + 1e-6 * i:.7f}\n" for i in range(200)))
        lap = os.path.join(tmp, "lap7km.csv")
        radius = 7000 / (2 * math.pi)
        n = 7000
        write(lap, "x_m,y_m\n" + "".join(
            f"{radius * math.cos(2 * math.pi * i / n):.3f},{radius * math.sin(2 * math.pi * i / n):.3f}\n"
            for i in range(n)))
        # The vehicle the ECU assumes is reported by --check, and refused outside the safety table.
        for extra, want, text in ((["--wheelbase-m", "2.8", "--steer-max-deg", "20"], 0,
                                   "vehicle: wheelbase 2.800 m"), (["--steer-max-deg", "30"], 2, "[5, 25]"),
                                  (["--wheelbase-m", "0.5"], 2, "--wheelbase-m"), (["--route-id", "256"], 2, "--route-id")):
            ecu = subprocess.run([a.ecu, "--path", lap, "--check", *extra], capture_output=True, text=True)
            both = ecu.stdout + ecu.stderr
            check(ecu.returncode == want and text in both and (want != 0 or "safety table steer <= 20.0 deg" in both),
                  f"lmpc-ecu --check {' '.join(extra)}: exit {ecu.returncode} (want {want}), '{text}' in: {both.strip()[:300]}")
        for f, want, text in ((comma, 2, ":3:"), (deg, 2, "degrees"), (lap, 0, "closed")):
            ecu = subprocess.run([a.ecu, "--path", f, "--check"], capture_output=True, text=True)
            both = ecu.stdout + ecu.stderr
            check(ecu.returncode == want and text in both,
                  f"lmpc-ecu --check {os.path.basename(f)}: exit {ecu.returncode} (want {want}), '{text}' in: {both.strip()}")
            sim = subprocess.run([a.sim, "--path", f, "--duration", "1", "--json"], capture_output=True, text=True)
            ok = sim.returncode == want and (want == 0 or text in sim.stderr)
            check(ok, f"tools/sil --path {os.path.basename(f)}: exit {sim.returncode} (want {want}): {sim.stderr.strip()}")

    failed = [w for ok, w in checks if not ok]
    for w in failed:
        print("FAIL", w)
    print(f"{len(checks) - len(failed)} passed, {len(failed)} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
