#!/usr/bin/env python3
"""Checks docs/lmpc.dbc against the firmware's constexpr frame tables, signal by signal, and
decodes frames encoded by the firmware codec with canmatrix.

Usage: test_dbc.py --dump PATH/protocol_table_dump --dbc PATH/lmpc.dbc
"""
import argparse
import json
import math
import subprocess
import sys

try:
    import canmatrix
    import canmatrix.formats
except ImportError:
    # python3-canmatrix is a Debian package; another python3 first on PATH does not see it.
    sys.path.append("/usr/lib/python3/dist-packages")
    import canmatrix
    import canmatrix.formats


def crc8_j1850(data):
    """Bitwise CRC-8 SAE J1850: poly 0x1D, init 0xFF, xorout 0xFF."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


class Checker:
    def __init__(self):
        self.errors = []
        self.checks = 0

    def eq(self, what, got, want):
        self.checks += 1
        if got != want:
            self.errors.append(f"{what}: DBC/canmatrix has {got!r}, firmware has {want!r}")

    def close(self, what, got, want, tol):
        self.checks += 1
        if not math.isclose(float(got), float(want), rel_tol=0, abs_tol=tol):
            self.errors.append(f"{what}: DBC/canmatrix has {got}, firmware has {want} (tolerance {tol})")

    def true(self, what, cond):
        self.checks += 1
        if not cond:
            self.errors.append(what)


def check_tables(c, db, frames):
    dbc_ids = {f.arbitration_id.id for f in db.frames}
    c.eq("set of frame ids", sorted(dbc_ids), sorted(f["id"] for f in frames))
    for t in frames:
        f = db.frame_by_id(canmatrix.ArbitrationId(t["id"]))
        if f is None:
            c.true(f"frame 0x{t['id']:03X} {t['name']} missing from the DBC", False)
            continue
        w = f"{t['name']} (0x{t['id']:03X})"
        c.eq(f"{w} name", f.name, t["name"])
        c.eq(f"{w} extended id", f.arbitration_id.extended, False)
        c.eq(f"{w} dlc", f.size, t["dlc"])
        c.eq(f"{w} GenMsgCycleTime", f.cycle_time, t["period_ms"])
        c.eq(f"{w} LmpcTimeoutMs", int(f.attributes.get("LmpcTimeoutMs", -1)), t["timeout_ms"])
        c.eq(f"{w} LmpcE2eDataId", int(f.attributes.get("LmpcE2eDataId", -1)), t["data_id"])
        c.eq(f"{w} transmitter", list(f.transmitters), [t["sender"]])
        c.true(f"{w} has no CM_ comment", bool(f.comment))
        c.eq(f"{w} signal names", sorted(s.name for s in f.signals), sorted(s["name"] for s in t["signals"]))
        for ts in t["signals"]:
            s = f.signal_by_name(ts["name"])
            if s is None:
                continue
            ws = f"{w}.{ts['name']}"
            c.eq(f"{ws} byte order Intel", s.is_little_endian, True)
            c.eq(f"{ws} start bit", s.start_bit, ts["start_bit"])
            c.eq(f"{ws} length", s.size, ts["length"])
            c.eq(f"{ws} signed", s.is_signed, ts["is_signed"])
            c.close(f"{ws} factor", s.factor, ts["factor"], 1e-12 * ts["factor"])
            c.close(f"{ws} offset", s.offset, ts["offset"], 1e-12)
            c.close(f"{ws} min", s.min, ts["min"], 1e-9 * ts["factor"])
            c.close(f"{ws} max", s.max, ts["max"], 1e-9 * ts["factor"])
            c.eq(f"{ws} unit", s.unit, ts["unit"])
            c.eq(f"{ws} VAL_ table", {int(k): v for k, v in s.values.items()},
                 {int(k): v for k, v in ts["values"].items()})
            c.true(f"{ws} has no CM_ comment", bool(s.comment))


def check_samples(c, db, frames, samples):
    for t in frames:
        c.true(f"no sample frame for {t['name']}", any(s["frame"] == t["name"] for s in samples))
    for n, smp in enumerate(samples):
        f = db.frame_by_id(canmatrix.ArbitrationId(smp["id"]))
        w = f"sample {n} ({smp['frame']})"
        if f is None:
            c.true(f"{w}: id 0x{smp['id']:03X} not in the DBC", False)
            continue
        data = bytes.fromhex(smp["hex"])
        c.eq(f"{w} length", len(data), f.size)
        data_id = int(f.attributes["LmpcE2eDataId"])
        c.eq(f"{w} E2E CRC (byte 0)", crc8_j1850([data_id & 0xFF, data_id >> 8] + list(data[1:])), data[0])
        decoded = f.decode(data)
        want = smp["values"]
        c.eq(f"{w} signals given", sorted(want), sorted(s.name for s in f.signals if s.name != "Crc"))
        for name, value in want.items():
            if name not in decoded:
                continue
            half_step = float(f.signal_by_name(name).factor) / 2
            c.close(f"{w} {name}", decoded[name].phys_value, value, half_step * (1 + 1e-9))
        # Re-encoding the decoded raw values must give the same bytes: no stray bits outside signals.
        raw = {name: d.raw_value for name, d in decoded.items()}
        c.eq(f"{w} canmatrix re-encode", bytes(f.encode(raw)).hex().upper(), smp["hex"])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dump", required=True, help="protocol_table_dump executable")
    ap.add_argument("--dbc", required=True, help="DBC file")
    args = ap.parse_args()

    c = Checker()
    c.eq("CRC-8 J1850 check value of 00 00 00 00", crc8_j1850([0, 0, 0, 0]), 0x59)
    c.eq("CRC-8 J1850 check value of F2 01 83", crc8_j1850([0xF2, 0x01, 0x83]), 0x37)

    dump = json.loads(subprocess.run([args.dump], check=True, capture_output=True, text=True).stdout)
    db = canmatrix.formats.loadp_flat(args.dbc)
    check_tables(c, db, dump["frames"])
    check_samples(c, db, dump["frames"], dump["samples"])

    for e in c.errors:
        print("FAIL", e)
    print(f"{c.checks} checks, {len(c.errors)} failed; {len(dump['frames'])} frames, {len(dump['samples'])} samples")
    return 1 if c.errors else 0


if __name__ == "__main__":
    sys.exit(main())
