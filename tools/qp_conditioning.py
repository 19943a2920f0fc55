#!/usr/bin/python3
"""Conditioning of the MPC's QPs in the increment and the scaled absolute-input form.

usage: tools/qp_conditioning.py DUMP.jsonl [--json] [--max-cond C]

DUMP: `lmpc_sim ... --dump-qp DUMP.jsonl` (format: tools/qp_check.py). A record is in the
increment form of eqs. 36-40 when its rows A are the cumulative sum S = kron(tril(ones), I_2),
in the scaled absolute form of firmware/control/qp_input_form.hpp when A = S^-1 D (D diagonal);
the increment form's H is recovered from the latter as S' D^-1 H_z D^-1 S. For both forms this
prints, over the records, the median and largest condition number of H (numpy, float64), and
what single precision does to the first move: the unconstrained minimizer -H^-1 f of each form
solved with float32 Cholesky (LAPACK spotrf via numpy) against float64, as the largest error of
the first steering and speed increments. The absolute form here is built from the definition
(S^-1, powers of two nearest 1/sqrt(diag)), not by the firmware's code.
--max-cond C: exit 1 unless every record's scaled absolute form has cond(H) <= C and factorizes
in float32 (the single-precision build needs no Hessian shift there).
"""
import argparse
import json
import sys

import numpy as np

NU = 2


def cumulative_sum(n):
    s = np.zeros((n, n))
    for i in range(n):
        s[i, i % NU:i + 1:NU] = 1
    return s


def scaled_absolute(h_inc, f_inc, s_inv):
    h_y = s_inv.T @ h_inc @ s_inv
    f_y = s_inv.T @ f_inc
    diag = np.diag(h_y)
    d = np.where(diag > 0, 2.0 ** np.round(-0.5 * np.log2(np.where(diag > 0, diag, 1))), 1.0)
    return (d[:, None] * h_y * d[None, :]), d * f_y, d


def first_move_float_error(h, f, to_increments):
    """Largest |first increment| error of -H^-1 f solved in float32 against float64."""
    x64 = to_increments(-np.linalg.solve(h, f))
    try:
        l32 = np.linalg.cholesky(h.astype(np.float32))
    except np.linalg.LinAlgError:
        return None
    y = np.linalg.solve(l32, -f.astype(np.float32))
    x32 = np.linalg.solve(l32.T, y).astype(np.float64)
    err = np.abs(to_increments(x32) - x64)
    return err[0], err[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dump")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--max-cond", type=float)
    a = ap.parse_args()
    cond_inc, cond_abs, err_inc, err_abs, fail_inc, fail_abs = [], [], [], [], 0, 0
    n_inc_records = n_abs_records = 0
    with open(a.dump) as fh:
        for line in fh:
            r = json.loads(line)
            H, f, A = np.array(r["H"], float), np.array(r["f"], float), np.array(r["A"], float)
            n = H.shape[0]
            s = cumulative_sum(n)
            s_inv = np.linalg.inv(s)
            if np.allclose(A, s):
                n_inc_records += 1
                h_inc, f_inc = H, f
            else:
                d = np.diag(A)
                if not np.allclose(A, s_inv @ np.diag(d)):
                    sys.exit("qp_conditioning: record %d: rows are neither S nor S^-1 D" % r["step"])
                n_abs_records += 1
                h_inc = s.T @ np.diag(1 / d) @ H @ np.diag(1 / d) @ s
                f_inc = s.T @ (f / d)
            h_z, f_z, d = scaled_absolute(h_inc, f_inc, s_inv)
            cond_inc.append(np.linalg.cond(h_inc))
            cond_abs.append(np.linalg.cond(h_z))
            e = first_move_float_error(h_inc, f_inc, lambda x: x)
            if e is None:
                fail_inc += 1
            else:
                err_inc.append(e)
            e = first_move_float_error(h_z, f_z, lambda z: s_inv @ (d * z))
            if e is None:
                fail_abs += 1
            else:
                err_abs.append(e)
    if not cond_inc:
        sys.exit("qp_conditioning: no records in %s" % a.dump)

    def summary(cond, err, fails):
        return {"cond_median": float(np.median(cond)), "cond_max": float(np.max(cond)),
                "float_cholesky_failures": fails,
                "float_first_move_err_max": {"speed_mps": float(max(e[0] for e in err)) if err else None,
                                             "steer_rad": float(max(e[1] for e in err)) if err else None}}

    res = {"records": len(cond_inc), "dumped_increment_form": n_inc_records, "dumped_absolute_form": n_abs_records,
           "increment_form": summary(cond_inc, err_inc, fail_inc),
           "scaled_absolute_form": summary(cond_abs, err_abs, fail_abs)}
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        print("%d QPs (%d dumped in the increment form, %d in the absolute form)" % (
            res["records"], n_inc_records, n_abs_records))
        for name in ("increment_form", "scaled_absolute_form"):
            q = res[name]
            e = q["float_first_move_err_max"]
            print("  %-21s cond(H) median %.3g max %.3g; float32 Cholesky failures %d; first move error"
                  " in float32, max: speed %s m/s, steering %s rad" % (
                      name, q["cond_median"], q["cond_max"], q["float_cholesky_failures"],
                      "%.2g" % e["speed_mps"] if e["speed_mps"] is not None else "-",
                      "%.2g" % e["steer_rad"] if e["steer_rad"] is not None else "-"))
    if a.max_cond is not None:
        q = res["scaled_absolute_form"]
        if q["cond_max"] > a.max_cond or q["float_cholesky_failures"]:
            print("qp_conditioning: FAIL: scaled absolute form cond max %.3g (limit %.3g), %d float32"
                  " Cholesky failures" % (q["cond_max"], a.max_cond, q["float_cholesky_failures"]))
            return 1
        print("qp_conditioning: ok (scaled absolute form cond <= %.3g, every record factorizes in float32)"
              % a.max_cond)
    return 0


if __name__ == "__main__":
    sys.exit(main())
