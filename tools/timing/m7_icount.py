"""Instruction counts of lmpc-m7.elf under qemu-system-arm (mps2-an500), per replay step.

QEMU runs with -icount shift=0: every guest instruction advances the virtual clock by 1 ns, and
the board's processor clock (25 MHz) is derived from it. The firmware times each Lmpc::step
with SysTick on the processor clock (firmware/m7/main.cpp, two reads around the call in
firmware/m7/replay.cpp) and prints "# step_ticks <k> <ticks>"; the loop replay
(firmware/m7/loop_replay.cpp) times each whole ControlLoop step the same way (the period's frames
into the loop, ControlLoop::step, the transmit gate and the sends) and prints
"# loop_ticks <k> <ticks>". Nothing stops the guest inside a step (no debugger, no semihosting
call), so no host time enters the count: the figures are exactly repeatable, and measure()
checks that by running the image twice. Resolution: one tick.

Ticks become instructions through the firmware's own calibration line ("# step_clock
loop_instructions=N ticks=T", a loop of exactly N instructions): the board's clock rate is
checked, not assumed. The ELF is not changed.
"""
import os
import subprocess
import tempfile

ICOUNT_SHIFT = 0


def qemu_command(elf, console_path, qemu="qemu-system-arm"):
    return [qemu, "-M", "mps2-an500", "-cpu", "cortex-m7", "-nographic", "-monitor", "none",
            "-serial", "none", "-icount", "shift=%d" % ICOUNT_SHIFT,
            "-chardev", "file,id=semi,path=%s" % console_path,
            "-semihosting-config", "enable=on,target=native,chardev=semi", "-kernel", elf]


def numbered(ticks, what):
    if sorted(ticks) != list(range(len(ticks))):
        raise RuntimeError("%s step times not numbered 0..n-1" % what)
    return [ticks[k] for k in range(len(ticks))]


def parse(output):
    """(instructions per tick, [ticks per Lmpc step], [ticks per loop step]) from the console
    text; the loop list is empty for an image built without the loop replay."""
    per_tick = None
    ticks, loop_ticks = {}, {}
    for line in output.splitlines():
        f = line.split()
        if line.startswith("# step_clock"):
            kv = dict(x.split("=") for x in f[2:])
            n, t = int(kv["loop_instructions"]), int(kv["ticks"])
            if t <= 0:
                raise RuntimeError("step clock calibration: %d ticks for %d instructions" % (t, n))
            per_tick = n / t
        elif line.startswith("# step_ticks"):
            ticks[int(f[2])] = int(f[3])
        elif line.startswith("# loop_ticks"):
            loop_ticks[int(f[2])] = int(f[3])
    if per_tick is None:
        raise RuntimeError("replay printed no step clock calibration")
    return per_tick, numbered(ticks, "replay"), numbered(loop_ticks, "loop replay")


def run_once(elf, qemu="qemu-system-arm", timeout_s=300):
    tmp = tempfile.mkdtemp(prefix="lmpc-m7-icount-")
    out_path = os.path.join(tmp, "console.txt")
    cmd = qemu_command(elf, out_path, qemu)
    r = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=timeout_s)
    with open(out_path, errors="replace") as f:
        output = f.read()
    os.remove(out_path)
    os.rmdir(tmp)
    if r.returncode != 0:
        raise RuntimeError("%s exited %d:\n%s%s" % (" ".join(cmd), r.returncode, output[-1500:], r.stderr[-500:]))
    return cmd, output


def measure(elf, runs=2, **kw):
    """Returns dict: steps (instructions per Lmpc step), loop_steps (instructions per ControlLoop
    step; empty without the loop replay), per_tick (instructions per SysTick tick, from the
    calibration loop), output (console text of the first run), command, runs. Raises when two
    runs disagree (the count would not be a deterministic proxy)."""
    results = [run_once(elf, **kw) for _ in range(runs)]
    parsed = [parse(out) for _, out in results]
    if any(p != parsed[0] for p in parsed[1:]):
        raise RuntimeError("step ticks differ between identical QEMU runs: the count is not deterministic")
    per_tick, ticks, loop_ticks = parsed[0]
    if abs(per_tick - round(per_tick)) > 0.01:
        raise RuntimeError("step clock calibration: %.4f instructions per tick, expected a whole number" % per_tick)
    per_tick = round(per_tick)
    return {"steps": [t * per_tick for t in ticks], "loop_steps": [t * per_tick for t in loop_ticks],
            "per_tick": per_tick, "output": results[0][1],
            "command": " ".join(results[0][0]), "runs": runs}


if __name__ == "__main__":
    import sys
    r = measure(sys.argv[1])
    s = sorted(r["steps"])
    print(len(s), "Lmpc steps; median", s[len(s) // 2], "max", s[-1], "instructions per tick", r["per_tick"])
    if r["loop_steps"]:
        s = sorted(r["loop_steps"])
        print(len(s), "ControlLoop steps; median", s[len(s) // 2], "max", s[-1])
