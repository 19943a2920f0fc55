"""Instruction counts of lmpc-m7.elf under qemu-system-arm (mps2-an500), per replay step.

QEMU runs with -icount shift=0 (every guest instruction advances virtual time by 1 ns) and
its gdbstub on a unix socket. Before the reset vector runs, a 16-byte snippet placed in the
free stack (painted over later by main) starts the CMSDK APB timer 0 of the board (0x40000000,
25 MHz PCLK: 40 ns per tick) from 0xFFFFFFFF: the stub's own memory writes do not reach device
registers. Instructions = ticks * 40 (resolution 40 instructions).
Measured: the counts are not exactly repeatable. With the default sleep=on, the virtual clock
also advances while QEMU waits on the host (gdbstub round trips, semihosting output), which only
ever adds time; with sleep=off QEMU jumps the clock to the timer's deadline at every stop, which
makes the timer useless. So measure_min() runs the replay several times and keeps each step's
minimum, an upper bound of the true count that tightens with the number of runs. A step is measured
from the entry of RobustSupervisor::update to the return of LtvMpc::step, which brackets the
inlined Lmpc::step (supervisor, adaptation, MPC) of firmware/m7/replay.cpp; the loop's own
bookkeeping and the printing of the command are outside. The ELF is not changed.
"""
import os
import socket
import subprocess
import tempfile
import time

ICOUNT_SHIFT = 0
NS_PER_INSN = 1 << ICOUNT_SHIFT
TIMER_NS_PER_TICK = 40  # 25 MHz PCLK of the MPS2 APB timers
TIMER0 = 0x40000000     # CTRL +0, VALUE +4, RELOAD +8
# mov.w r0, #0x40000000; mvn.w r1, #0; str r1, [r0, #8]; str r1, [r0, #4]; movs r1, #1;
# str r1, [r0]; done: b done   (RELOAD = VALUE = 0xFFFFFFFF, CTRL = enable)
TIMER_START_CODE = "4ff080406ff000018160416001210160fee7"
TIMER_START_DONE = 0x10


class Rsp:
    """The few GDB remote-protocol packets needed: breakpoints, continue, memory, registers."""

    def __init__(self, path, timeout_s):
        deadline = time.time() + 10
        while True:
            try:
                self.s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
                self.s.connect(path)
                break
            except OSError:
                if time.time() > deadline:
                    raise
                time.sleep(0.05)
        self.s.settimeout(timeout_s)
        self.buf = b""

    def _read_packet(self):
        while True:
            i = self.buf.find(b"$")
            j = self.buf.find(b"#", i + 1) if i >= 0 else -1
            if i >= 0 and j >= 0 and len(self.buf) >= j + 3:
                data = self.buf[i + 1:j]
                self.buf = self.buf[j + 3:]
                self.s.sendall(b"+")
                return data.decode()
            chunk = self.s.recv(65536)
            if not chunk:
                raise EOFError("gdbstub closed")
            self.buf += chunk

    def cmd(self, text):
        body = text.encode()
        self.s.sendall(b"$" + body + b"#" + ("%02x" % (sum(body) & 0xFF)).encode())
        return self._read_packet()

    def read32(self, addr):
        r = self.cmd("m%x,4" % addr)
        return int.from_bytes(bytes.fromhex(r), "little")

    def pc(self):
        return int.from_bytes(bytes.fromhex(self.cmd("g")[120:128]), "little")


def symbol(elf, nm, needle):
    out = subprocess.run([nm, elf], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and needle in parts[2]:
            return int(parts[0], 16)
    raise LookupError("%s not in %s" % (needle, elf))


def call_return_addresses(elf, objdump, caller_start, caller_size, callee):
    """Addresses just after every `bl callee` inside the caller (Thumb-2 bl is 4 bytes)."""
    out = subprocess.run([objdump, "-d", elf, "--start-address=0x%x" % caller_start,
                          "--stop-address=0x%x" % (caller_start + caller_size)],
                         capture_output=True, text=True, check=True).stdout
    rets = []
    for line in out.splitlines():
        if "\tbl\t" in line and ("%x " % callee) in line.split("\tbl\t")[1] + " ":
            rets.append(int(line.split(":")[0], 16) + 4)
    return rets


def measure(elf, qemu="qemu-system-arm", nm="arm-none-eabi-nm", objdump="arm-none-eabi-objdump",
            timeout_s=300):
    """Returns dict: steps (per-step instruction counts), total (instructions from reset to the
    last step's end), output (semihosting console text)."""
    sup = symbol(elf, nm, "_ZN4lmpc16RobustSupervisor6update")
    sizes = subprocess.run([nm, "-S", elf], capture_output=True, text=True, check=True).stdout
    mpc = next(int(l.split()[0], 16) for l in sizes.splitlines()
               if len(l.split()) == 4 and l.split()[3].startswith("_ZN4lmpc6LtvMpcINS_7MpcDims") and "4stepI" in l)
    # LtvMpc::step is called from Lmpc::step, which the compiler may or may not inline into
    # runReplay: the returns of the calls in whichever of the two holds them.
    rets = []
    for caller in ("_ZN4lmpc2m79runReplay", "_ZN4lmpc4LmpcINS_7MpcDims"):
        for l in sizes.splitlines():
            parts = l.split()
            if len(parts) == 4 and parts[3].startswith(caller) and (caller != "_ZN4lmpc4LmpcINS_7MpcDims" or "4stepI" in parts[3]):
                rets += call_return_addresses(elf, objdump, int(parts[0], 16) & ~1, int(parts[1], 16), mpc & ~1)
    if not rets:
        raise LookupError("no call of LtvMpc::step in runReplay or Lmpc::step")
    tmp = tempfile.mkdtemp(prefix="lmpc-m7-icount-")
    sock = os.path.join(tmp, "gdb.sock")
    out_path = os.path.join(tmp, "console.txt")
    cmd = [qemu, "-M", "mps2-an500", "-cpu", "cortex-m7", "-nographic", "-monitor", "none",
           "-serial", "none", "-icount", "shift=%d" % ICOUNT_SHIFT,
           "-chardev", "file,id=semi,path=%s" % out_path,
           "-semihosting-config", "enable=on,target=native,chardev=semi",
           "-chardev", "socket,id=gdb0,path=%s,server=on,wait=off" % sock, "-gdb", "chardev:gdb0",
           "-S", "-kernel", elf]
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    steps = []
    try:
        g = Rsp(sock, timeout_s)
        g.cmd("?")
        snippet = symbol(elf, nm, "__stack_limit")
        regs = g.cmd("g")  # r0..r15 first, 8 hex digits each; pc at 15
        g.cmd("M%x,%x:%s" % (snippet, len(TIMER_START_CODE) // 2, TIMER_START_CODE))
        g.cmd("G" + regs[:120] + snippet.to_bytes(4, "little").hex() + regs[128:])
        g.cmd("Z0,%x,2" % (snippet + TIMER_START_DONE))
        g.cmd("c")
        g.cmd("z0,%x,2" % (snippet + TIMER_START_DONE))
        g.cmd("G" + regs)  # back to the reset state; the timer keeps running
        ticks = lambda: 0xFFFFFFFF - g.read32(TIMER0 + 4)
        for a in [sup & ~1] + rets:
            g.cmd("Z0,%x,2" % a)
        start = None
        last = 0
        while True:
            try:
                stop = g.cmd("c")
            except (EOFError, ConnectionError):
                break
            if not stop.startswith("T"):
                break  # W/X: the program exited
            pc = g.pc()
            t = ticks()
            if pc == (sup & ~1) and start is None:
                start = t
            elif pc in rets and start is not None:
                steps.append((t - start) * TIMER_NS_PER_TICK / NS_PER_INSN)
                start = None
                last = t
            # QEMU's stub does not step over a breakpoint itself: lift it for one instruction.
            g.cmd("z0,%x,2" % pc)
            g.cmd("s")
            g.cmd("Z0,%x,2" % pc)
    finally:
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    with open(out_path, errors="replace") as f:
        output = f.read()
    return {"steps": steps, "total": last * TIMER_NS_PER_TICK / NS_PER_INSN, "output": output,
            "command": " ".join(cmd)}


def measure_min(elf, runs=3, **kw):
    """measure() `runs` times; per step the smallest count (leaked host time only adds)."""
    results = [measure(elf, **kw) for _ in range(runs)]
    n = len(results[0]["steps"])
    if any(len(r["steps"]) != n for r in results):
        raise RuntimeError("replay step counts differ between runs")
    best = dict(results[0])
    best["steps"] = [min(r["steps"][k] for r in results) for k in range(n)]
    best["spread"] = max(max(r["steps"]) for r in results) - max(best["steps"])
    best["runs"] = runs
    return best


if __name__ == "__main__":
    import sys
    r = measure_min(sys.argv[1])
    s = sorted(r["steps"])
    print(len(s), "steps; median", s[len(s) // 2], "max", s[-1], "total", r["total"])
    print(r["output"][-200:])
