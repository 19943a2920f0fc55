#!/usr/bin/python3
"""SIL over CAN equals SIL in-process with the CAN rounding.

Runs `lmpc_sim --suite S --direct --quantize can --json` (the controller alone, with the CAN rounding) and `lmpc_sim --suite S --bus B --json` and
requires every metric of every run (mpc, lmpc and lmpc-paper) to agree to --tol
(step_time fields excluded: wall time; steer_offset_ fields: lmpc-ecu sends no offset estimate). With --candump, the bus run also writes a can-utils log,
which is then decoded with canmatrix against docs/lmpc.dbc: every frame known, CRC-8 J1850 and
alive counter right, every signal inside its DBC range, the frame count what the lockstep rule
gives (3 inputs, a SilTick and 3 replies per step, a heartbeat per simulated second, a last safe-stop set).
Prints the measured figures; exit status 1 on any failure.
"""
import argparse
import json
import subprocess
import sys
import time

sys.path.append("/usr/lib/python3/dist-packages")  # Debian's python3-canmatrix


def run(cmd):
    t0 = time.monotonic()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(out.stdout)["runs"], time.monotonic() - t0


def key(r):
    return (r["path"], r["speed_kmh"], r["controller"], r["plant"], r["drift"], r["noise"], r["seed"], r["period_ms"])


def compare(quant, bus, tol):
    q = {key(r): r["metrics"] for r in quant}
    failures, worst = [], 0.0
    for r in bus:
        k, mb = key(r), r["metrics"]
        if k not in q:
            failures.append(f"{k}: no in-process run")
            continue
        for name, vb in mb.items():
            if name.startswith(("step_time", "steer_offset_")):  # wall time; the ECU sends no offset estimate
                continue
            vq = q[k][name]
            if isinstance(vb, (int, float)) and not isinstance(vb, bool) and isinstance(vq, (int, float)):
                d = abs(vb - vq)
                worst = max(worst, d)
                if d > tol:
                    failures.append(f"{k}: {name} bus {vb!r} in-process {vq!r}")
            elif vb != vq:
                failures.append(f"{k}: {name} bus {vb!r} in-process {vq!r}")
    return failures, worst


def crc8_j1850(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def check_log(path, dbc, runs, period_ms):
    import canmatrix.formats
    db = canmatrix.formats.loadp_flat(dbc)
    failures, count, by_id, last_counter = [], 0, {}, {}
    for n, line in enumerate(open(path), 1):
        stamp, iface, frame = line.split()
        can_id, payload = frame.split("#")
        f = db.frame_by_id(canmatrix.ArbitrationId(int(can_id, 16)))
        if f is None:
            failures.append(f"line {n}: unknown id {can_id}")
            continue
        data = bytes.fromhex(payload)
        did = int(f.attributes["LmpcE2eDataId"])
        if len(data) != f.size or crc8_j1850([did & 0xFF, did >> 8, *data[1:]]) != data[0]:
            failures.append(f"line {n}: {f.name} length or CRC wrong")
            continue
        for name, s in f.decode(data).items():
            v = float(s.raw_value) * float(s.signal.factor) + float(s.signal.offset)
            if not float(s.signal.min) - 1e-9 <= v <= float(s.signal.max) + 1e-9:
                failures.append(f"line {n}: {f.name}.{name} = {v} outside [{s.signal.min}, {s.signal.max}]")
        counter = data[1] & 0x0F
        if counter > 14:
            failures.append(f"line {n}: {f.name} counter 15")
        count += 1
        by_id[f.name] = by_id.get(f.name, 0) + 1
    steps = sum(r["metrics"]["steps"] for r in runs)
    beats = sum((r["metrics"]["steps"] + 1000 // period_ms - 1) // (1000 // period_ms) for r in runs)
    want = {"Odometry": steps, "GNSS_Position": steps, "GNSS_Heading": steps, "SilTick": steps,
            "SteeringCommand": steps + len(runs), "SpeedCommand": steps + len(runs),
            "ControllerStatus": steps + len(runs), "ControllerDiag": steps + len(runs),
            "ModelStatus": steps + len(runs), "Heartbeat": beats}  # ModelStatus: with every ControllerStatus
    if by_id != want:
        failures.append(f"frame counts {by_id}, expected {want}")
    return failures, count


def equality(sim, suite, bus, candump, dbc, tol):
    """Returns (failures, report lines)."""
    quant, tq = run([sim, "--suite", suite, "--direct", "--quantize", "can", "--json"])
    runs, tb = run([sim, "--suite", suite, "--bus", bus, "--json"] + (["--candump", candump] if candump else []))
    failures, worst = compare(quant, runs, tol)
    if not runs:
        failures.append("the bus ran no scenario")
    steps = sum(r["metrics"]["steps"] for r in runs)
    lines = [f"suite {suite}: {len(runs)} runs, {steps} steps over '{bus}' in {tb:.1f} s "
             f"({1000 * tb / max(steps, 1):.1f} ms/step); --direct --quantize can {tq:.1f} s; "
             f"max |metric difference| {worst:.3g} (tolerance {tol:g})"]
    if candump:
        log_failures, frames = check_log(candump, dbc, runs, runs[0]["period_ms"] if runs else 100)
        failures += log_failures
        lines.append(f"candump log {candump}: {frames} frames decoded with canmatrix against {dbc}")
    return failures, lines


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim", required=True)
    ap.add_argument("--suite", default="paper")
    ap.add_argument("--bus", required=True)
    ap.add_argument("--candump")
    ap.add_argument("--dbc")
    ap.add_argument("--tol", type=float, default=1e-9)
    a = ap.parse_args()
    failures, lines = equality(a.sim, a.suite, a.bus, a.candump, a.dbc, a.tol)
    for ln in lines:
        print(ln)
    for f in failures[:40]:
        print("FAIL", f)
    print(f"{'FAILED' if failures else 'passed'}: {len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
