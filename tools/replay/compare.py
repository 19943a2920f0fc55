#!/usr/bin/env python3
"""Compares two replay outputs (lmpc-replay / lmpc-m7.elf) step by step.

Commands must agree to --tol (absolute, in m/s and rad); the QP status, the fallback flag and
the supervisor's drift flag and reasons must be identical. QP iteration counts may differ by
rounding and are only reported. Usage: compare.py REFERENCE OTHER [--tol 1e-9]
"""
import argparse
import struct
import sys


def load(path):
    scalar_bytes, steps, meta = None, {}, ""
    with open(path) as f:
        for line in f:
            if line.startswith("# lmpc-replay"):
                meta = line[2:].strip()
                fields = dict(kv.split("=") for kv in line.split()[2:])
                scalar_bytes = int(fields["scalar_bytes"])
            elif line[:1].isdigit():
                k, v, d, status, iters, fallback, drifted, reasons = line.split()
                steps[int(k)] = (decode(v, scalar_bytes), decode(d, scalar_bytes), status, int(iters), fallback,
                                 drifted, reasons)
    if scalar_bytes is None or not steps:
        sys.exit(f"compare: {path}: no replay output")
    return meta, steps


def decode(hexbits, nbytes):
    raw = int(hexbits, 16).to_bytes(nbytes, "big")
    return struct.unpack(">d" if nbytes == 8 else ">f", raw)[0]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("reference")
    ap.add_argument("other")
    ap.add_argument("--tol", type=float, default=1e-9)
    ap.add_argument("--label", default="")
    a = ap.parse_args()
    _, ref = load(a.reference)
    _, oth = load(a.other)
    errors = []
    if sorted(ref) != sorted(oth):
        errors.append(f"step sets differ: {len(ref)} vs {len(oth)} steps")
    max_dv = max_dd = 0.0
    worst = (0, 0.0)
    exact = iter_diff = 0
    for k in sorted(set(ref) & set(oth)):
        r, o = ref[k], oth[k]
        dv, dd = abs(r[0] - o[0]), abs(r[1] - o[1])
        max_dv, max_dd = max(max_dv, dv), max(max_dd, dd)
        if max(dv, dd) > worst[1]:
            worst = (k, max(dv, dd))
        exact += (dv == 0 and dd == 0)
        iter_diff += r[3] != o[3]
        if not (dv <= a.tol and dd <= a.tol):
            errors.append(f"step {k}: |dv|={dv:.3g} |d delta|={dd:.3g} above {a.tol:g}")
        if (r[2], r[4], r[5], r[6]) != (o[2], o[4], o[5], o[6]):
            errors.append(f"step {k}: status/fallback/drift/reasons {r[2:3] + r[4:]} vs {o[2:3] + o[4:]}")
    n = len(ref)
    print(f"{a.label or a.other}: {n} steps, max |dv| = {max_dv:.3g} m/s, max |d delta| = {max_dd:.3g} rad "
          f"(worst step {worst[0]}), bit-identical steps {exact}/{n}, QP iteration count differs on {iter_diff}, "
          f"tolerance {a.tol:g}: {'ok' if not errors else 'FAILED'}")
    for e in errors[:10]:
        print("  " + e)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
