#!/usr/bin/env python3
"""Compares the frames lmpc-m7.elf's loop replay sent with lmpc-ecu's frames in the candump log.

The log (candump -L, tools/replay/record-loop-log) is read here on its own, not through the
header the image was built from: frames below 0x200 go to the ECU and a SilTick (0x1F0) closes a
step; the ECU's frames after a tick are that step's; after the last tick the step's set ends with
its ControllerStatus (and the ModelStatus and Heartbeat right after it), the rest is the set lmpc-ecu sends on
SIGTERM (the image's "SL" line). The image prints "L <k> ID#HEX..." per step.

Double image (scalar_bytes=8): every frame equal byte for byte, ControllerStatus' StepTime
(bytes 6-7, the ECU's wall time) and its CRC (byte 0) excepted. Float image: the command
signals (SteerAngleCmd, SpeedCmd) within --raw-tol raw CAN units (default 1), their alive
counters equal; the other frames' differences are counted and printed, not failed.
--plant K moves step K's SteerAngleCmd in the log by 4 raw units (0.0004 rad) before comparing:
the check must then fail, in double and in float (CTest m7_loop_planted).

Usage: check_loop.py LOG.candump (--output M7.txt | --elf lmpc-m7.elf [--qemu QEMU]) [--plant K]
Exit 0 equal, 1 different, 2 bad input.
"""
import argparse
import subprocess
import sys

TICK, STATUS, HEARTBEAT, STEER, SPEED, MODEL = 0x1F0, 0x300, 0x301, 0x200, 0x201, 0x304
PLANT_RAW = 4  # --plant: beyond the float tolerance too


def die(msg):
    print("check_loop: " + msg, file=sys.stderr)
    sys.exit(2)


def frame(text):
    cid, data = text.split("#")
    return int(cid, 16), bytes.fromhex(data)


def load_log(path):
    """[(ecu frames of step k)], the stop set."""
    frames = []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            parts = line.split()
            try:
                if len(parts) != 3 or not parts[0].startswith("(") or "#" not in parts[2]:
                    raise ValueError
                cid, data = frame(parts[2])
                if cid > 0x7FF or len(data) > 8:
                    raise ValueError
            except ValueError:
                die(f"{path}:{n}: not a candump -L line")
            frames.append((cid, data))
    steps, current, ticks = [], None, 0
    for cid, data in frames:
        if cid < 0x200:
            if current is not None:
                steps.append(current)
                current = None
            if cid == TICK:
                ticks += 1
                current = []
        elif current is None:
            die(f"{path}: an ECU frame outside a step")
        else:
            current.append((cid, data))
    if current is None:
        die(f"{path}: the log does not end with the ECU's frames")
    # The last tick's set: up to its ControllerStatus, the ModelStatus after it and a Heartbeat
    # right after them.
    end = next((i for i, (cid, _) in enumerate(current) if cid == STATUS), None)
    if end is None:
        die(f"{path}: the last step has no ControllerStatus")
    end += 1
    if end < len(current) and current[end][0] == MODEL:
        end += 1
    if end < len(current) and current[end][0] == HEARTBEAT:
        end += 1
    steps.append(current[:end])
    if len(steps) != ticks:
        die(f"{path}: {ticks} ticks but {len(steps)} steps")
    return steps, current[end:]


def load_output(text):
    scalar_bytes, steps, stop, done = None, {}, None, None
    for line in text.splitlines():
        if line.startswith("# loop-replay "):
            kv = dict(x.split("=") for x in line.split()[2:] if "=" in x)
            scalar_bytes = int(kv["scalar_bytes"])
        elif line.startswith("# loop done"):
            done = line
        elif line.startswith("L ") or line.startswith("SL "):
            parts = line.split()
            got = [frame(x) for x in parts[2:]]
            if line.startswith("SL"):
                stop = got
            else:
                steps[int(parts[1])] = got
    if scalar_bytes is None or done is None:
        die("the image printed no loop replay (built without LMPC_M7_LOOP_DIR?)")
    return scalar_bytes, [steps[k] for k in sorted(steps)], stop, done


def raw16(data):
    return int.from_bytes(data[2:4], "little", signed=True)


def compare(log_steps, log_stop, out_steps, out_stop, exact, raw_tol):
    failures, other_differ, worst = [], 0, {STEER: 0, SPEED: 0}
    if len(out_steps) != len(log_steps):
        failures.append(f"{len(out_steps)} steps replayed, {len(log_steps)} in the log")
    pairs = list(zip(log_steps, out_steps)) + [(log_stop, out_stop or [])]
    for k, (want, got) in enumerate(pairs):
        name = "stop set" if k == len(pairs) - 1 else f"step {k}"
        if len(want) != len(got):
            failures.append(f"{name}: {len(got)} frames sent, {len(want)} in the log")
        for (wid, wd), (gid, gd) in zip(want, got):
            if wid != gid or len(wd) != len(gd):
                failures.append(f"{name}: sent {gid:03X} ({len(gd)} B) where the log has {wid:03X} ({len(wd)} B)")
                continue
            keep = [i for i in range(len(wd)) if not (wid == STATUS and (i == 0 or i >= 6))]
            same = all(wd[i] == gd[i] for i in keep)
            if wid in (STEER, SPEED):
                d = abs(raw16(wd) - raw16(gd))
                worst[wid] = max(worst[wid], d)
                if exact and not same:
                    failures.append(f"{name}: {gid:03X}#{gd.hex().upper()} != log {wid:03X}#{wd.hex().upper()}")
                elif not exact and (d > raw_tol or wd[1] != gd[1] or wd[4:] != gd[4:]):
                    failures.append(f"{name}: {gid:03X}#{gd.hex().upper()} vs log {wid:03X}#{wd.hex().upper()}: "
                                    f"{d} raw units apart (tolerance {raw_tol}) or counter/padding differ")
            elif not same:
                if exact:
                    failures.append(f"{name}: {gid:03X}#{gd.hex().upper()} != log {wid:03X}#{wd.hex().upper()}")
                else:
                    other_differ += 1
    return failures, other_differ, worst


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("log")
    ap.add_argument("--output", help="the image's console output")
    ap.add_argument("--elf", help="run this image under QEMU's mps2-an500")
    ap.add_argument("--qemu", default="qemu-system-arm")
    ap.add_argument("--plant", type=int, help="move step K's SteerAngleCmd in the log by 4 raw units first")
    ap.add_argument("--raw-tol", type=int, default=1)
    a = ap.parse_args()
    if bool(a.output) == bool(a.elf):
        ap.error("give --output or --elf")
    if a.elf:
        cmd = [a.qemu, "-M", "mps2-an500", "-cpu", "cortex-m7", "-nographic", "-monitor", "none", "-serial", "none",
               "-chardev", "stdio,id=semi", "-semihosting-config", "enable=on,target=native,chardev=semi",
               "-kernel", a.elf]
        r = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=300)
        text = r.stdout
        if r.returncode != 0:
            print(f"check_loop: {a.elf} exited {r.returncode} (its own comparison failed or it crashed)")
    else:
        text = open(a.output).read()
    log_steps, log_stop = load_log(a.log)
    if a.plant is not None:
        for i, (cid, data) in enumerate(log_steps[a.plant]):
            if cid == STEER:
                raw = (raw16(data) + PLANT_RAW + 0x8000) % 0x10000 - 0x8000
                log_steps[a.plant][i] = (cid, data[:2] + raw.to_bytes(2, "little", signed=True) + data[4:])
                print(f"check_loop: planted: step {a.plant}'s SteerAngleCmd {PLANT_RAW} raw units off in the log")
                break
    scalar_bytes, out_steps, out_stop, done = load_output(text)
    exact = scalar_bytes == 8
    failures, other, worst = compare(log_steps, log_stop, out_steps, out_stop, exact, a.raw_tol)
    frames = sum(len(s) for s in log_steps) + len(log_stop)
    print(f"check_loop: {'double' if exact else 'float'} image, {len(out_steps)} steps + stop set, {frames} frames "
          f"in the log; max |raw diff| SteerAngleCmd {worst[STEER]}, SpeedCmd {worst[SPEED]}"
          + ("" if exact else f"; {other} non-command frames differ (not checked in float)"))
    print(f"check_loop: image: {done[2:]}")
    for f in failures[:10]:
        print("  FAIL " + f)
    if len(failures) > 10:
        print(f"  ... {len(failures) - 10} more")
    ok = not failures and (not a.elf or r.returncode == 0)
    print("check_loop: " + ("equal" if ok else "DIFFERENT"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
