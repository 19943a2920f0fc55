#!/usr/bin/python3
"""The speed-change suite (tools/sil --suite speed, docs/results.md "Speed changes") judged against the road.

An arc (R 60 m) and a lane change (3.5 m over 50 m), the curve 40 m ahead, driven from rest and
through 30->50, 30->60 and 50->30 km/h changes that fall on the curve, by the dynamic plant with
its speed loop lagging by 0.4 and 0.8 s, with sensor noise, to a stop at the route's end. Every
figure is the harness's road metric (the true CG against the route's dense polyline), never the
controller's.
track : every run under --max-err (default 0.15 m) from the road while more than 1 m before the
        end, no safe stop, no false alarm, no command-limit violation.
end   : every run ends at rest within --max-end-gap (default 0.3 m) of the last point.
bus   : one case over the firmware loop behind the loopback bus (--bus loopback) equals the
        controller alone with the CAN rounding (--direct --quantize can), every metric but the step time.
--table prints the per-case maxima as a markdown table. Exit status 1 if a check failed.
"""
import argparse
import json
import subprocess
import sys
import tempfile


def sim_json(cmd):
    out = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(out.stdout)["runs"]


def summarize(runs):
    """Per case (group): runs and the worst road error before the end, gap at rest, heading error."""
    groups = {}
    for r in runs:
        m = r["metrics"]
        g = groups.setdefault(r["group"], {"err": 0, "gap": 0, "head": 0, "n": 0})
        g["err"] = max(g["err"], m["max_abs_road_err_before_end_m"])
        g["gap"] = max(g["gap"], m["end_gap_m"])
        g["head"] = max(g["head"], m["max_abs_heading_err_deg"])
        g["n"] += 1
    return groups


def table(groups):
    lines = ["| case (road, speeds in km/h, plant speed lag) | runs | max road error before the end (m) | "
             "max gap at rest to the end (m) | max heading error (deg) |", "|---|---|---|---|---|"]
    for k, g in groups.items():
        lines.append(f"| {k} s | {g['n']} | {g['err']:.3f} | {g['gap']:.3f} | {g['head']:.2f} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim", required=True)
    ap.add_argument("--seeds", type=int, default=0, help="noise seeds per case (0: the suite's 3)")
    ap.add_argument("--max-err", type=float, default=0.15)
    ap.add_argument("--max-end-gap", type=float, default=0.3)
    ap.add_argument("--table", action="store_true")
    ap.add_argument("--no-bus", action="store_true", help="skip the loopback-bus equality")
    a = ap.parse_args()
    checks = []

    def check(ok, what):
        checks.append((bool(ok), what))
        if not ok:
            print("FAIL", what, flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [a.sim, "--suite", "speed", "--json", "--route-dir", tmp]
        if a.seeds:
            cmd += ["--seeds", str(a.seeds)]
        runs = sim_json(cmd)
        check(len(runs) >= 16, f"the suite ran {len(runs)} runs (16 cases)")
        for r in runs:
            m, name = r["metrics"], f'{r["group"]} seed={r["seed"]}'
            check(m["max_abs_road_err_before_end_m"] <= a.max_err,
                  f"{name}: {m['max_abs_road_err_before_end_m']:.3f} m from the road (<= {a.max_err})")
            check(not m["safe_stop_requested"] and m["false_alarms"] == 0 and m["command_limit_violations"] == 0,
                  f"{name}: safe stop {m['safe_stop_requested']}, false alarms {m['false_alarms']}, "
                  f"limit violations {m['command_limit_violations']}")
            check(m["route_completed"] and m["end_gap_m"] <= a.max_end_gap,
                  f"{name}: at rest {m['end_gap_m']:.3f} m from the route's end (<= {a.max_end_gap})")
        groups = summarize(runs)
        if not a.no_bus and runs:
            r0 = next(r for r in runs if r["group"].startswith("arc 30-50 lag 0.4"))
            single = [a.sim, "--path", r0["path"], "--road", r0["road"] if r0.get("road") else r0["path"],
                      "--controller", "lmpc", "--plant", "dynamic", "--drift", "none", "--noise", "--seed", "1",
                      "--speed-profile", "file", "--speed-kmh", "108", "--decel-max", "2",
                      "--start-speed-kmh", "30", "--plant-speed-lag-s", "0.4", "--duration", "60", "--json"]
            quant = sim_json(single + ["--direct", "--quantize", "can"])[0]["metrics"]
            bus = sim_json(single + ["--bus", "loopback"])[0]["metrics"]
            for m in (quant, bus):  # wall time, and estimates the ECU does not send over CAN
                for k in [k for k in m if k == "step_time_max_us" or k.startswith("steer_offset_")]:
                    m.pop(k)
            diff = {k: (quant[k], bus.get(k)) for k in quant if quant[k] != bus.get(k)}
            check(not diff, f"bus: arc 30-50 over the loopback bus equals --direct --quantize can (differs: {diff})")
            check(quant["max_abs_road_err_before_end_m"] <= a.max_err,
                  f"bus: arc 30-50 with the CAN rounding {quant['max_abs_road_err_before_end_m']:.3f} m from the road")
    if a.table:
        print(table(groups))
    print(f"{sum(ok for ok, _ in checks)} passed, {sum(not ok for ok, _ in checks)} failed")
    return 0 if checks and all(ok for ok, _ in checks) else 1


if __name__ == "__main__":
    sys.exit(main())
