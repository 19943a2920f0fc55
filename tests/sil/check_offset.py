#!/usr/bin/python3
"""Steering offset (issue 14, item 4; docs/deviations.md "Steering offset"): the car's road wheels
point O rad off what its angle sensor reads (tools/sil --steer-offset-rad O), the product (lmpc)
identifies O and removes it from its prediction and its command.

must-show : O = +-0.02 rad on the double lane change (30, 40, 50 km/h) and on an arc (a 40 m straight
            into 120 deg of R 60 m, 20 s; 30, 40, 50 km/h), dynamic plant, no drift: max |e_lat| over
            the run <= 0.05 m (the harness's road metric), the estimate within 0.002 rad of O from
            at most 10 s to the end of the run, no safe stop, no false alarm, no command-limit
            violation (the command sent, i.e. the sensor's angle, inside +-steer_max).
aligned   : O = 0 on the same runs: the estimate ends within 0.002 rad of 0.
period    : O = +0.02 rad at --period-ms 20 on the lane change at 50 km/h: the same bars.
bus       : O = +0.02 rad, the firmware loop (lmpc-ecu) behind the loopback bus, lane change at
            50 km/h: max |e_lat| <= 0.05 m.
hurts     : the lane change at 50 km/h without the identification (--tune steer_offset=0) stays
            above 0.05 m (the offset must really hurt, or the must-show says nothing). Every
            must-show line also prints its figure without the identification.
Every figure is the harness's (the true reference point against the road); the controller's own
estimate is read only as the identified offset. Prints one line per failed check and a closing
'N passed, N failed' line.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

OFFSET_RAD = 0.02
MAX_LAT_M = 0.05
IDENTIFIED_S = 10.0
TOLERANCE_RAD = 0.002  # tools/sim/runner.hpp kSteerOffsetTolerance_rad


def write_arc(path):
    """A 40 m straight, 120 deg of radius 60 m to the left, 150 m straight; 0.5 m spacing."""
    ds, radius, turn = 0.5, 60.0, math.radians(120)
    pts = [(i * ds, 0.0) for i in range(81)]
    n = int(radius * turn / ds)
    for i in range(1, n + 1):
        t = i * ds / radius
        pts.append((40 + radius * math.sin(t), radius * (1 - math.cos(t))))
    x0, y0 = pts[-1]
    pts += [(x0 + i * ds * math.cos(turn), y0 + i * ds * math.sin(turn)) for i in range(1, 301)]
    with open(path, "w") as f:
        f.write("# x_m y_m\n")
        f.writelines(f"{x:.4f},{y:.4f}\n" for x, y in pts)


def run(sim, path, kmh, offset, extra=(), duration=None):
    cmd = [sim, "--path", path, "--speed-kmh", str(kmh), "--controller", "lmpc", "--drift", "none",
           "--steer-offset-rad", repr(offset), "--json"] + list(extra)
    if duration:
        cmd += ["--duration", str(duration)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(out.stdout)["runs"][0]["metrics"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim", required=True)
    ap.add_argument("--write-arc", metavar="FILE", help="only write the arc route to FILE (for tools/sil --path)")
    a = ap.parse_args()
    if a.write_arc:
        write_arc(a.write_arc)
        return 0
    checks = []

    def check(ok, what):
        checks.append((bool(ok), what))

    def clean(m, name):
        check(not m["safe_stop_requested"], f"{name}: safe stop")
        check(m["false_alarms"] == 0, f"{name}: {m['false_alarms']} false alarms")
        check(m["command_limit_violations"] == 0, f"{name}: {m['command_limit_violations']} command-limit violations")

    def identified(m, name, offset):
        t = m["steer_offset_identified_s"]
        check(t is not None and t <= IDENTIFIED_S,
              f"{name}: estimate {m['steer_offset_est_final_rad']} rad, within {TOLERANCE_RAD} of {offset} "
              f"from {t} s (bar {IDENTIFIED_S} s)")

    with tempfile.TemporaryDirectory() as tmp:
        arc = os.path.join(tmp, "arc.csv")
        write_arc(arc)
        cases = [("dlc", "dlc", kmh, None) for kmh in (30, 40, 50)] + [("arc", arc, kmh, 20) for kmh in (30, 40, 50)]
        for label, path, kmh, duration in cases:
            for offset in (OFFSET_RAD, -OFFSET_RAD, 0.0):
                m = run(a.sim, path, kmh, offset, duration=duration)
                name = f"{label} {kmh} km/h offset {offset:+.3f} rad"
                line = (f"{name}: max |e_lat| {m['max_abs_lat_m']:.4f} m, estimate "
                        f"{m['steer_offset_est_final_rad']:+.5f} rad, identified at {m['steer_offset_identified_s']} s")
                if offset != 0.0:
                    off = run(a.sim, path, kmh, offset, ["--tune", "steer_offset=0"], duration=duration)
                    line += f"; without identification {off['max_abs_lat_m']:.4f} m"
                print(line)
                clean(m, name)
                identified(m, name, offset)
                if offset != 0.0:
                    check(m["max_abs_lat_m"] <= MAX_LAT_M, f"{name}: max |e_lat| {m['max_abs_lat_m']:.4f} m > {MAX_LAT_M}")
        m = run(a.sim, "dlc", 50, OFFSET_RAD, ["--period-ms", "20"])
        name = f"dlc 50 km/h offset {OFFSET_RAD:+.3f} rad, 20 ms"
        print(f"{name}: max |e_lat| {m['max_abs_lat_m']:.4f} m, identified at {m['steer_offset_identified_s']} s")
        clean(m, name)
        identified(m, name, OFFSET_RAD)
        check(m["max_abs_lat_m"] <= MAX_LAT_M, f"{name}: max |e_lat| {m['max_abs_lat_m']:.4f} m > {MAX_LAT_M}")
        m = run(a.sim, "dlc", 50, OFFSET_RAD, ["--bus", "loopback"])
        name = f"dlc 50 km/h offset {OFFSET_RAD:+.3f} rad, lmpc-ecu over the loopback bus"
        print(f"{name}: max |e_lat| {m['max_abs_lat_m']:.4f} m")
        clean(m, name)
        check(m["max_abs_lat_m"] <= MAX_LAT_M, f"{name}: max |e_lat| {m['max_abs_lat_m']:.4f} m > {MAX_LAT_M}")
        m = run(a.sim, "dlc", 50, OFFSET_RAD, ["--tune", "steer_offset=0"])
        print(f"dlc 50 km/h offset {OFFSET_RAD:+.3f} rad without identification: max |e_lat| {m['max_abs_lat_m']:.4f} m")
        check(m["max_abs_lat_m"] > MAX_LAT_M,
              f"without identification max |e_lat| {m['max_abs_lat_m']:.4f} m <= {MAX_LAT_M}: the case does not test it")
    failed = [w for ok, w in checks if not ok]
    for w in failed:
        print("FAIL", w)
    print(f"{len(checks) - len(failed)} passed, {len(failed)} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
