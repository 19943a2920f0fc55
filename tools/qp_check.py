#!/usr/bin/python3
"""Independent check of dumped QP solutions (the SIL runner's --dump-qp JSON-lines format).

Each line: {"step":k,"H":[[..]],"f":[..],"A":[[..]],"lbA":[..],"ubA":[..],"lb":[..],"ub":[..],
"x":[..],"y_bounds":[..],"y_rows":[..],"status":"solved","iterations":N} for the problem
    min 0.5 x'Hx + f'x  s.t.  lbA <= A x <= ubA,  lb <= x <= ub
with multipliers signed so that H x + f + A' y_rows + y_bounds = 0 (y > 0: upper bound active,
y < 0: lower bound active, 0: inactive).

For every record with status "solved" it checks, with |.| the infinity norm:
  stationarity    |Hx + f + A'y_r + y_b| / (1 + |H| |x| + |f| + |A'| |y_r| + |y_b|)
  primal          max(lb - x, x - ub, lbA - Ax, Ax - ubA, 0) / (1 + b_max)
  complementarity max over constraints of  y+ |ub - v|  and  y- |v - lb|
                  / ((1 + |y|) (1 + b_max)),  v = x or Ax,  y = y_b or y_r
  objective       |obj(x) - obj_cvxopt| / max(1, |obj_cvxopt|)
where b_max is the largest |bound| of the record. Each must be <= --tol (default 1e-6). The
reference objective comes from cvxopt.solvers.qp on the same data with tight tolerances; bounds
with lower == upper are passed to it as equality constraints.

Prints one summary line; exits 1 on any failure or if fewer than --min-count records were
checked, 2 on unreadable input.
"""

import argparse
import json
import sys

import numpy as np
from cvxopt import matrix, solvers


def kkt_residuals(H, f, A, lbA, ubA, lb, ub, x, yb, yr):
    inf = lambda v: float(np.max(np.abs(v))) if v.size else 0.0
    mat_inf = lambda m: float(np.max(np.sum(np.abs(m), axis=1))) if m.size else 0.0
    grad = H @ x + f + A.T @ yr + yb
    stat = inf(grad) / (1 + mat_inf(H) * inf(x) + inf(f) + mat_inf(A.T) * inf(yr) + inf(yb))
    ax = A @ x
    b_max = max(inf(lb), inf(ub), inf(lbA), inf(ubA))
    viol = max(0.0, float(np.max(lb - x)), float(np.max(x - ub)),
               float(np.max(lbA - ax)) if ax.size else 0.0, float(np.max(ax - ubA)) if ax.size else 0.0)
    primal = viol / (1 + b_max)
    comp = 0.0
    for v, lo, hi, y in ((x, lb, ub, yb), (ax, lbA, ubA, yr)):
        if v.size:
            comp = max(comp, float(np.max(np.maximum(y, 0) * np.abs(hi - v))),
                       float(np.max(np.maximum(-y, 0) * np.abs(v - lo))))
    y_inf = max(inf(yb), inf(yr))
    comp /= (1 + y_inf) * (1 + b_max)
    return stat, primal, comp


def reference_objective(H, f, A, lbA, ubA, lb, ub):
    n = H.shape[0]
    rows = np.vstack([A, np.eye(n)])
    lo = np.concatenate([lbA, lb])
    hi = np.concatenate([ubA, ub])
    eq = lo == hi
    ineq = ~eq
    G = np.vstack([rows[ineq], -rows[ineq]])
    h = np.concatenate([hi[ineq], -lo[ineq]])
    kwargs = {}
    if np.any(eq):
        kwargs = {"A": matrix(rows[eq]), "b": matrix(lo[eq])}
    opts = {"show_progress": False, "abstol": 1e-12, "reltol": 1e-12, "feastol": 1e-12, "maxiters": 200}
    sol = solvers.qp(matrix(0.5 * (H + H.T)), matrix(f), matrix(G), matrix(h), options=opts, **kwargs)
    xr = np.array(sol["x"]).ravel()
    return 0.5 * xr @ H @ xr + f @ xr, sol["status"]


def check_record(rec, tol):
    arr = lambda k: np.array(rec[k], dtype=float)
    H, f, A = arr("H"), arr("f"), arr("A")
    n = f.size
    A = A.reshape(-1, n)
    lbA, ubA, lb, ub = arr("lbA"), arr("ubA"), arr("lb"), arr("ub")
    x, yb, yr = arr("x"), arr("y_bounds"), arr("y_rows")
    stat, primal, comp = kkt_residuals(H, f, A, lbA, ubA, lb, ub, x, yb, yr)
    obj = 0.5 * x @ H @ x + f @ x
    obj_ref, ref_status = reference_objective(H, f, A, lbA, ubA, lb, ub)
    obj_err = abs(obj - obj_ref) / max(1.0, abs(obj_ref))
    worst = {"stationarity": stat, "primal": primal, "complementarity": comp, "objective": obj_err}
    failed = [k for k, v in worst.items() if not v <= tol]
    return worst, failed, ref_status


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dump", help="JSON-lines file of QP records")
    ap.add_argument("--tol", type=float, default=1e-6, help="bound on every scaled residual")
    ap.add_argument("--min-count", type=int, default=1, help="fail if fewer solved records were checked")
    ap.add_argument("--max-report", type=int, default=10, help="failing records printed in detail")
    args = ap.parse_args()

    checked = failures = skipped = 0
    worst = {"stationarity": 0.0, "primal": 0.0, "complementarity": 0.0, "objective": 0.0}
    try:
        with open(args.dump) as fh:
            for line_no, line in enumerate(fh, 1):
                if not line.strip():
                    continue
                rec = json.loads(line)
                if rec.get("status") != "solved":
                    skipped += 1
                    continue
                res, failed, ref_status = check_record(rec, args.tol)
                checked += 1
                for k, v in res.items():
                    worst[k] = max(worst[k], v) if v == v else float("inf")
                if failed:
                    failures += 1
                    if failures <= args.max_report:
                        detail = " ".join(f"{k}={res[k]:.3g}" for k in failed)
                        print(f"FAIL line {line_no} step {rec.get('step')}: {detail} (cvxopt {ref_status})")
    except (OSError, ValueError, KeyError) as e:
        print(f"qp_check: cannot read {args.dump}: {e}", file=sys.stderr)
        return 2

    summary = " ".join(f"{k}={v:.2e}" for k, v in worst.items())
    print(f"qp_check: {checked} solved records checked, {failures} failed, {skipped} not solved skipped; "
          f"worst {summary} (tol {args.tol:g})")
    if checked < args.min_count:
        print(f"qp_check: fewer than --min-count {args.min_count} records checked", file=sys.stderr)
        return 1
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
