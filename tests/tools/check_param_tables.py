#!/usr/bin/python3
"""Every field of every configuration struct has a row in its parameter table.

Reads the structs' bodies from the headers (a data member is a line `TYPE NAME = ...;` or
`TYPE NAME{...};` at the struct's top level) and the tables' LMPC_PARAM rows, independently of
the C++ code, and fails naming each field without a row (or a row without a field).
usage: check_param_tables.py REPO_ROOT
"""
import re
import sys

STRUCTS = [  # (header, struct, table header, table name)
    ("firmware/control/mpc_config.hpp", "MpcConfig", "firmware/control/param_table.hpp", "MpcConfig"),
    ("firmware/control/model_adaptation.hpp", "AdaptationParams", "firmware/control/param_table.hpp", "AdaptationParams"),
    ("firmware/control/drift_supervisor_params.hpp", "SupervisorParams", "firmware/control/param_table.hpp",
     "SupervisorParams"),
    ("firmware/app/safety_limits.hpp", "SafetyLimits", "firmware/app/loop_params.hpp", "SafetyLimits"),
]
# LoopConfig's sub-structs are tables of their own; its scalars are LoopParams<L>.
LOOP = ("firmware/app/control_loop.hpp", "LoopConfig", "firmware/app/loop_params.hpp", "L",
        {"mpc", "supervisor", "adaptation", "limits"})


def fields(text, struct):
    m = re.search(r"struct\s+" + struct + r"\s*\{", text)
    if not m:
        raise SystemExit(f"struct {struct} not found")
    depth, i, body = 1, m.end(), []
    while depth:
        c = text[i]
        depth += c == "{"
        depth -= c == "}"
        body.append(c if depth == 1 or (depth == 2 and c == "{") else (c if depth >= 1 else ""))
        i += 1
    names = set()
    for line in re.sub(r"//[^\n]*", "", "".join(body)).split(";"):
        line = " ".join(line.split())
        mm = re.match(r"^(?:[\w:<>]+\s+)+(\w+)\s*(?:=|\{)", line)
        if mm and "(" not in line.split("=")[0]:
            names.add(mm.group(1))
            # further declarators of the same line: `Scalar q_x = 10, q_y = 10;`
            names.update(re.findall(r",\s*(\w+)\s*(?:=|\{)", line[mm.end():]))
    return names


def rows(text, struct):
    return set(re.findall(r"LMPC_PARAM\(\s*" + struct + r"\s*,\s*(\w+)", text))


def main():
    root = sys.argv[1]
    bad = []
    for header, struct, table_header, tname in STRUCTS + [LOOP[:4]]:
        have = fields(open(f"{root}/{header}").read(), struct)
        if struct == "LoopConfig":
            have -= LOOP[4]
        got = rows(open(f"{root}/{table_header}").read(), tname)
        for f in sorted(have - got):
            bad.append(f"{struct}::{f} has no row in {table_header}")
        for f in sorted(got - have):
            bad.append(f"{table_header}: row {f} names no field of {struct}")
        print(f"{struct}: {len(have)} fields, {len(got)} rows")
    for b in bad:
        print("FAIL", b)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
