#!/usr/bin/env python3
"""The loop replay's log readers refuse what is not a lockstep log, each with its own message:
lmpc-loop-log-gen (the header for lmpc-m7.elf) exits 1, tools/replay/check_loop.py exits 2.
A small valid log (two steps, a ModelStatus and a Heartbeat after the last status, a stop set) is split the same
way by both: the header's step ends, and check_loop.py's verdict on a matching and a differing
image output. Usage: test_loop_log.py LMPC_LOOP_LOG_GEN CHECK_LOOP_PY"""
import os
import subprocess
import sys
import tempfile

GEN, CHECK = sys.argv[1], sys.argv[2]
failures = []


def expect(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        failures.append(what)


def line(cid, data):
    return f"(1.000000) vcan0 {cid}#{data}\n"


STEP0 = [line("102", "00" * 8), line("100", "11" * 8), line("101", "22" * 8), line("1F0", "CB00640000000000"),
         line("200", "01" * 8), line("201", "02" * 8), line("302", "03" * 8), line("300", "04" * 8),
         line("301", "05" * 8)]
STEP1 = [line("102", "06" * 8), line("1F0", "1101C80000000000"), line("200", "07" * 8), line("300", "08" * 8),
         line("304", "0A" * 8), line("301", "09" * 8)]
STOP = [line("200", "0A" * 8), line("300", "0B" * 8)]
VALID = STEP0 + STEP1 + STOP

with tempfile.TemporaryDirectory(prefix="lmpc-loop-log-") as tmp:
    route = os.path.join(tmp, "route.csv")
    r = subprocess.run([GEN, "route", route], capture_output=True, text=True)
    expect(r.returncode == 0 and open(route).readline() == "x_m,y_m\n", "route written")

    def gen(lines):
        log = os.path.join(tmp, "log.candump")
        open(log, "w").writelines(lines)
        hdr = os.path.join(tmp, "out.hpp")
        r = subprocess.run([GEN, "header", log, route, hdr], capture_output=True, text=True)
        return r, log, hdr

    def check(log, output):
        out = os.path.join(tmp, "m7.txt")
        open(out, "w").write(output)
        return subprocess.run([sys.executable, CHECK, log, "--output", out], capture_output=True, text=True)

    bad = {
        "not a candump -L frame": STEP0[:3] + ["garbage\n"] + STEP0[3:],
        "an ECU frame before the first SilTick": [line("200", "00" * 8)] + VALID,
        "no SilTick": [line("102", "00" * 8)],
        "the last step has no ControllerStatus": STEP0 + [line("1F0", "1101C80000000000"), line("200", "07" * 8)],
    }
    for why, lines in bad.items():
        r, log, _ = gen(lines)
        expect(r.returncode == 1 and why in r.stderr, f"lmpc-loop-log-gen refuses a log with {why} (exit {r.returncode})")
        c = check(log, "# loop-replay scalar_bytes=8\n# loop done\n")
        expect(c.returncode == 2 and "check_loop:" in c.stderr, f"check_loop.py refuses it too (exit {c.returncode})")

    r, log, hdr = gen(VALID)
    text = open(hdr).read() if r.returncode == 0 else ""
    expect(r.returncode == 0 and "kSteps = 2;" in text and "kStepEnd[kSteps + 1] = {\n    5, 9, 11," in text,
           "a valid log: 2 steps, step ends 5 and 9 (the ModelStatus and Heartbeat after the last status), stop set to 11")
    frames = lambda ls: " ".join(x.split()[2] for x in ls if x.split()[2][:1] in "23")  # noqa: E731
    image = ("# loop-replay scalar_bytes=8\nL 0 " + frames(STEP0) + "\nL 1 " + frames(STEP1) + "\nSL 2 " + frames(STOP) +
             "\n# loop done ok\n")
    c = check(log, image)
    expect(c.returncode == 0, "check_loop.py: the log's own frames are equal")
    expect(check(log, image.replace("300#" + "04" * 8, "300#04" + "04" * 5 + "FFFF")).returncode == 0,
           "check_loop.py: ControllerStatus StepTime (bytes 6-7) is not compared")
    expect(check(log, image.replace("201#" + "02" * 8, "201#0203" + "02" * 6)).returncode == 1,
           "check_loop.py: a SpeedCommand one byte off fails")
    expect(check(log, image.replace(" 301#" + "09" * 8, "")).returncode == 1,
           "check_loop.py: a missing Heartbeat fails")

print(f"{len(failures)} failed")
sys.exit(1 if failures else 0)
