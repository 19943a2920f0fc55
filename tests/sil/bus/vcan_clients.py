#!/usr/bin/python3
"""lmpc-ecu on vcan0 against real clients (can-utils, python3-can, canmatrix). Needs vcan0.

periodic : lmpc-ecu in periodic mode fed by python-can at 10 Hz; cansend injects a bad CRC,
           counter 15, a repeated and a jumped counter (valid CRC), a wrong length, wheel speeds
           out of range (valid CRC; a NaN cannot be carried by the integer signal), unknown ids;
           cangen bursts random frames. The ECU must not crash, must count the rejections (its
           counter dump on SIGTERM), flag them in ControllerStatus, and every command candump
           captured meanwhile must be inside the limits (decoded with canmatrix).
equality : the paper suite (mpc, lmpc, lmpc-paper) over vcan0 equals --direct --quantize can
           (compare_runs.py), its log decodes.
outages  : lmpc-ecu --lockstep driven by python-can; GNSS silent 0.5 s, 3 s and for good,
           odometry silent, a bus-off error frame (safe stop, Heartbeat BusOffCount); each with
           the reaction of docs/can.md.
faults   : tools/sil --suite faults over vcan0 (tests/sil/faults/check_faults.py --bus vcan0):
           the bus-level faults with lmpc-ecu as a process, equal to the loopback runs.
lifecycle: periodic lmpc-ecu --rt against tools/vehicle-example (python-can, the DBC only, its own
           car): Standby without VehicleRequest, refused 30 m off and facing backwards with the
           reason bits, no command before Engage while Ready, none within one period after
           DriverOverride, SpeedLimit caps the speed command, a lost request latches a stop
           that ResetSafeStop clears at a standstill only, SIGTERM while driving: ramp,
           standstill, Released, exit 0; wheels that never stop: the 3 s hold, Released, exit 6.
routes   : periodic lmpc-ecu --rt, the car of tools/vehicle-example, routes sent with tools/send-route
           while driving: followed from the next step (ControllerDiag RouteId, LateralError), a
           corrupted transfer (checksum, a segment's CRC) refused and the old route kept; the
           route counters. routes-stream: on its own lmpc-ecu, 250 m streamed in 60-point
           windows (the car at SpeedLimit 5 m/s) to a standstill at the end.
routes-none, routes-reanchor: lmpc-ecu without --path waits in
           Standby (NoRoute) until a route arrives; a re-anchored GNSS frame (FrameEpoch 1) and
           its route: no drift verdict, no safe stop (docs/can.md, "Frame epochs").
replay   : a SIL run's candump log, inputs replayed with canplayer into a fresh lmpc-ecu, gives
           the recorded commands and status again (StepTime, the overrun flag and the CRC over
           them excepted: wall time).
Prints one line per check; exit status 1 if any failed.
"""
import argparse
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time

sys.path.append("/usr/lib/python3/dist-packages")  # Debian's python3-can and python3-canmatrix
T_IMPORT = time.monotonic()
import can  # noqa: E402
import canmatrix.formats  # noqa: E402
T_IMPORT = time.monotonic() - T_IMPORT

IFACE = "vcan0"
T = 0.1
STEER_MAX = math.radians(25)
STEER_STEP = math.radians(64.7) * T
IDS = {"pos": 0x100, "head": 0x101, "odo": 0x102}
DATA_ID = {0x100: 0x4C10, 0x101: 0x4C11, 0x102: 0x4C12, 0x1F0: 0x4C1F}
TICK = 0x1F0  # SilTick: lmpc-ecu --lockstep steps on it
results = []


def check(ok, what):
    results.append(bool(ok))
    print(("ok   " if ok else "FAIL ") + what, flush=True)


def crc8_j1850(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def frame(can_id, counter, fields, crc_ok=True):
    """Intel layout: fields = [(start_bit, length, raw)], E2E header in bytes 0..1."""
    v = counter & 0x0F
    for start, length, raw in fields:
        v |= (raw & ((1 << length) - 1)) << start
    data = bytearray((v << 8).to_bytes(8, "little"))  # bit 0 of v is bit 8 of the frame
    did = DATA_ID[can_id]
    data[0] = crc8_j1850([did & 0xFF, did >> 8, *data[1:]]) ^ (0 if crc_ok else 0xFF)
    return bytes(data)


def inputs(x_m, v_mps, counter):
    """Straight path along x, heading 0, RTK fix, dual-antenna heading."""
    return {
        0x102: frame(0x102, counter, [(16 - 8, 16, round(v_mps / 0.01)), (32 - 8, 16, 0), (48 - 8, 16, 0)]),
        0x100: frame(0x100, counter, [(12 - 8, 4, 4), (16 - 8, 24, round(x_m / 0.001)), (40 - 8, 24, 0)]),
        0x101: frame(0x101, counter, [(12 - 8, 4, 3), (16 - 8, 20, 0), (36 - 8, 16, 10)]),
    }


def tick(sim_time_ms, counter):
    return frame(TICK, counter, [(16 - 8, 32, sim_time_ms)])


class Decoder:
    def __init__(self, dbc):
        self.db = canmatrix.formats.loadp_flat(dbc)

    def __call__(self, can_id, data):
        f = self.db.frame_by_id(canmatrix.ArbitrationId(can_id))
        did = int(f.attributes["LmpcE2eDataId"])
        ok = len(data) == 8 and crc8_j1850([did & 0xFF, did >> 8, *data[1:]]) == data[0]
        return f.name, ok, {n: float(s.raw_value) * float(s.signal.factor) + float(s.signal.offset)
                            for n, s in f.decode(bytes(data)).items()}


def read_report(path):
    """lmpc-ecu --report: {event: {key: value}} of the last event of each kind (docs/app.md)."""
    events = {}
    if os.path.exists(path):
        for line in open(path):
            if not line.endswith("\n") or not line.startswith("event="):
                continue
            kv = dict(item.split("=", 1) for item in line.split())
            events[kv.pop("event")] = kv
    return events


class Ecu:
    """lmpc-ecu as a child: started when its --report says ready, its counters from the report's
    exit event (stderr to a file, for messages and the state lines)."""

    def __init__(self, binary, path_csv, extra, workdir, name):
        self.err_path = os.path.join(workdir, name + ".stderr")
        self.report_path = os.path.join(workdir, name + ".report")
        self.err = open(self.err_path, "w")
        path = ["--path", path_csv] if path_csv else []  # None: no start-up route (routes-none)
        self.p = subprocess.Popen([binary, "--can", IFACE, *path, "--report", self.report_path, *extra],
                                  stderr=self.err)
        deadline = time.monotonic() + 20
        while "ready" not in read_report(self.report_path):
            if self.p.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"lmpc-ecu did not start: {open(self.err_path).read()}")
            time.sleep(0.05)

    def stop(self, timeout=20):
        self.p.send_signal(signal.SIGTERM)
        try:
            rc = self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            self.p.kill()
            rc = "killed"
        self.err.close()
        text = open(self.err_path).read()
        exit_event = read_report(self.report_path).get("exit", {})
        counters = {k[len("fault."):]: int(v) for k, v in exit_event.items() if k.startswith("fault.")}
        return rc, counters, text


class Reader(threading.Thread):
    """python-can reader of the ECU's frames (ids 0x200, 0x201, 0x300, 0x301)."""

    def __init__(self):
        super().__init__(daemon=True)
        self.bus = can.Bus(interface="socketcan", channel=IFACE,
                           can_filters=[{"can_id": 0x200, "can_mask": 0x7FE}, {"can_id": 0x300, "can_mask": 0x7FE}])
        self.msgs, self.stop_flag, self.statuses, self.error_frames = [], False, 0, 0
        self.start()

    def run(self):
        while not self.stop_flag:
            m = self.bus.recv(0.1)
            if m is not None and m.is_error_frame:
                self.error_frames += 1
            elif m is not None:
                self.msgs.append((m.arbitration_id, bytes(m.data)))
                if m.arbitration_id == 0x300:
                    self.statuses += 1

    def close(self):
        self.stop_flag = True
        self.join()
        self.bus.shutdown()


def steps_of(msgs, dec):
    """Groups replies per step: the commands before each ControllerStatus."""
    steps, cur = [], {}
    for can_id, data in msgs:
        name, ok, v = dec(can_id, data)
        if not ok:
            cur["crc_bad"] = True
        if can_id == 0x200:
            cur["steer"] = v["SteerAngleCmd"]
        elif can_id == 0x201:
            cur["speed"] = v["SpeedCmd"]
        elif can_id == 0x300:
            cur.update(v)
            steps.append(cur)
            cur = {}
        elif can_id == 0x301 and steps:  # sent after its step's status
            steps[-1]["hb"] = v
    return steps


def check_limits(steps, what):
    bad, prev = [], None
    for k, s in enumerate(steps):
        if s.get("crc_bad"):
            bad.append(f"step {k}: CRC")
        if "steer" in s:
            if abs(s["steer"]) > STEER_MAX + 1e-4 or not 0 <= s["speed"] <= 30:
                bad.append(f"step {k}: {s['steer']:.4f} rad {s['speed']:.2f} m/s")
            if prev is not None and (abs(s["steer"] - prev["steer"]) > STEER_STEP + 2e-4 or
                                     s["speed"] - prev["speed"] > 0.05 + 0.011 or prev["speed"] - s["speed"] > 0.2 + 0.011):
                bad.append(f"step {k}: rate {prev['steer']:.4f}->{s['steer']:.4f} rad {prev['speed']:.2f}->{s['speed']:.2f} m/s")
            prev = s
    check(not bad, f"{what}: {sum('steer' in s for s in steps)} command sets inside |steer| <= 25 deg, "
                   f"0..30 m/s, 64.7 deg/s, +0.5/-2 m/s^2 {bad[:3]}")


def cansend(arg):
    subprocess.run(["cansend", IFACE, arg], check=True)


def hexframe(can_id, data):
    return f"{can_id:03X}#{data.hex().upper()}"


# --- periodic mode, bad frames and fuzzing -------------------------------------------------------
def periodic(a, dec, path_csv, work):
    v = 10 / 3.6
    ecu = Ecu(a.ecu, path_csv, ["--auto-engage", "--speed-kmh", "10"], work, "periodic")
    cap_path = os.path.join(work, "periodic.candump")
    cap = subprocess.Popen(["candump", "-L", IFACE], stdout=open(cap_path, "w"))
    reader = Reader()
    tx = can.Bus(interface="socketcan", channel=IFACE)
    state = {"counter": 0, "x": 0.0, "last": None, "run": True}
    lock = threading.Lock()

    def feed():
        t0 = time.monotonic()
        k = 0
        while state["run"]:
            with lock:
                fr = inputs(state["x"], v, state["counter"])
                for cid in (0x102, 0x100, 0x101):
                    tx.send(can.Message(arbitration_id=cid, data=fr[cid], is_extended_id=False))
                state["last"] = (state["counter"], state["x"])
                state["counter"] = (state["counter"] + 1) % 15
                state["x"] += v * T
            k += 1
            time.sleep(max(0.0, t0 + k * T - time.monotonic()))

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    time.sleep(1.5)  # active, tracking

    def at_mid_period():
        time.sleep(0.05)
        with lock:
            return state["last"]

    c, x = at_mid_period()
    cansend(hexframe(0x100, frame(0x100, c, [(4, 4, 4), (8, 24, round(x / 0.001))], crc_ok=False)))  # bad CRC
    c, x = at_mid_period()
    cansend(hexframe(0x100, frame(0x100, 15, [(4, 4, 4), (8, 24, round(x / 0.001))])))  # counter 15
    with lock:  # the frame just sent, again at once (python-can): counter repeated
        c, x = state["last"]
        tx.send(can.Message(arbitration_id=0x100, data=inputs(x, v, c)[0x100], is_extended_id=False))
    c, x = at_mid_period()
    cansend(hexframe(0x101, inputs(x, v, (c + 6) % 15)[0x101]))  # counter jump of 6
    c, x = at_mid_period()
    cansend("102#0102")  # wrong length
    for raw in (0x7FFF, 0x8000, round(81 / 0.01)):  # 327.67, -327.68, 81 m/s: outside [-20, 80]
        c, x = at_mid_period()
        cansend(hexframe(0x102, frame(0x102, (c + 1) % 15, [(8, 16, raw)])))
    # Unknown ids: 0x123 lies in the ECU's receive block 0x100-0x1FF (counted), 0x7FF and 0x0FF
    # outside it (dropped by the kernel filter).
    for f in ("123#0011223344556677", "7FF#00", "0FF#DEADBEEF"):
        cansend(f)
    subprocess.run(["cangen", IFACE, "-I", "100", "-L", "8", "-D", "r", "-g", "2", "-n", "100"], check=True)
    # Ids 0x000..0x12B (inputs among them, our outputs not, so the capture stays the ECU's),
    # random lengths and data.
    subprocess.run(["cangen", IFACE, "-I", "i", "-L", "r", "-D", "r", "-g", "1", "-n", "300"], check=True)
    time.sleep(1.0)
    # Two signals 0.3 s apart: the second does not cut the ramp (from 2.8 m/s at 2 m/s^2: 1.4 s),
    # it only ends the 3 s wait for a standstill that never comes (the feeder's wheels keep
    # turning).
    t_sig = time.monotonic()
    ecu.p.send_signal(signal.SIGTERM)
    time.sleep(0.3)
    rc, counters, text = ecu.stop()  # the second signal; safe-stop ramp while still fed, then exit
    t_exit = time.monotonic() - t_sig
    state["run"] = False
    feeder.join()
    time.sleep(0.3)
    reader.close()
    tx.shutdown()
    cap.send_signal(signal.SIGINT)
    cap.wait(5)
    # The feeder's wheel speed stays at 10 km/h: the ECU ramps its command to 0 and, the second
    # signal having come, exits 6 at once instead of waiting the 3 s hold (docs/integration.md).
    check(rc == 6 and "second stop signal" in text and "second signal, speed command 0" in text and
          1.2 < t_exit < 3.5,
          f"periodic: lmpc-ecu survived the injections; two SIGTERMs: exit {rc} (6: speed command 0, no standstill "
          f"measured) {t_exit:.2f} s after the first (the 1.4 s ramp, not the 3 s hold)")
    print("     counters: " + " ".join(f"{k} {v}" for k, v in counters.items() if v), flush=True)
    check(counters.get("bad_crc", 0) >= 2, f"periodic: bad CRC counted ({counters.get('bad_crc')}; 1 cansend + cangen)")
    check(counters.get("out_of_range", 0) >= 4, f"periodic: counter 15 and 3 wheel speeds out of range counted "
                                                f"({counters.get('out_of_range')})")
    check(counters.get("counter_repeated", 0) >= 1 and counters.get("counter_jump", 0) >= 1,
          f"periodic: repeated and jumped counters counted (repeated {counters.get('counter_repeated')}, "
          f"jump {counters.get('counter_jump')})")
    check(counters.get("wrong_length", 0) >= 1, f"periodic: wrong length counted ({counters.get('wrong_length')})")
    # 0x123 by cansend and cangen's 0x104..0x12B (40 ids; 0x103 is VehicleRequest) are inside the
    # block; the rest is not. Of cangen's ids, the route frames 0x110..0x113 are known: outside a
    # transfer they are counted as route_frames_ignored, the other 36 and 0x123 as unknown_id.
    unknown, route_ignored = counters.get("unknown_id", 0), counters.get("route_frames_ignored", 0)
    check(unknown >= 37 and route_ignored >= 4,
          f"periodic: unknown ids inside the receive block counted ({unknown}; 1 cansend + 36 cangen ids), "
          f"cangen's route ids as ignored route frames ({route_ignored}; 4), those outside dropped by the "
          f"kernel's CAN_RAW filter")
    check(counters.get("odometry_timeouts", -1) == 0, "periodic: no odometry timeout (fed at 10 Hz throughout)")
    steps = steps_of(reader.msgs, dec)
    flags = [int(s["FaultFlags"]) for s in steps]
    check(any(f & 0b100 for f in flags) and any(f & 0b1000 for f in flags),
          f"periodic: ControllerStatus flagged GNSS (bit 2) and odometry (bit 3) rejections "
          f"({sum(bool(f & 0b100) for f in flags)} and {sum(bool(f & 0b1000) for f in flags)} steps)")
    check(sum("steer" in s for s in steps) > 20, f"periodic: python-can read {len(steps)} status frames, "
                                                 f"{sum('steer' in s for s in steps)} command sets")
    cap_steps = steps_of([(int(fr.split('#')[0], 16), bytes.fromhex(fr.split('#')[1]))
                          for fr in (ln.split()[2] for ln in open(cap_path))
                          if int(fr.split('#')[0], 16) in (0x200, 0x201, 0x300)], dec)
    check_limits(cap_steps, f"periodic: candump captured {len(cap_steps)} steps; decoded with canmatrix")
    check(cap_steps and cap_steps[-1].get("speed", 1) == 0 and cap_steps[-1]["SafeStopRequest"] == 1,
          "periodic: SIGTERM ramped the speed command to 0 in a safe stop")


# --- lockstep: unplugged inputs and bus-off ------------------------------------------------------
def lockstep(a, dec, path_csv, work, name, steps, send_ids, action=None):
    v = 30 / 3.6
    ecu = Ecu(a.ecu, path_csv, ["--lockstep", "--auto-engage", "--speed-kmh", "30"], work, name)
    reader = Reader()
    tx = can.Bus(interface="socketcan", channel=IFACE)
    counters = {0x100: 0, 0x101: 0, 0x102: 0}
    for k in range(steps):
        for cid in (0x102, 0x100, 0x101):
            if cid in send_ids(k):
                data = inputs(k * v * T, v, counters[cid])[cid]
                tx.send(can.Message(arbitration_id=cid, data=data, is_extended_id=False))
                counters[cid] = (counters[cid] + 1) % 15
        if action:
            action(k)
        # The period ends: the tick makes step k run at (k + 1) T with the frames sent since.
        tx.send(can.Message(arbitration_id=TICK, data=tick(round((k + 1) * T * 1000), k % 15), is_extended_id=False))
        deadline = time.monotonic() + 5
        while reader.statuses < k + 1 and time.monotonic() < deadline:
            time.sleep(0.002)
        if reader.statuses < k + 1:
            break
    rc, fc, text = ecu.stop()
    time.sleep(0.3)
    reader.close()
    tx.shutdown()
    st = steps_of(reader.msgs, dec)
    check(rc == 0 and len(st) >= steps, f"{name}: lmpc-ecu answered {len(st)} of {steps} steps (+1 at the stop), "
                                       f"exit {rc}")
    check_limits(st, name)
    return st, fc


def first(st, pred, start=0):
    return next((k for k in range(start, len(st)) if pred(st[k])), None)


def outages(a, dec, path_csv, work):
    ALL = {0x100, 0x101, 0x102}
    ODO = {0x102}
    GNSS = {0x100, 0x101}

    # GNSS silent 0.5 s (steps 30..34), then a bus-off error frame after step 60's inputs.
    # 110 steps: the safe-stop ramp from 8.3 m/s at 2 m/s^2 takes 42 of them.
    st, fc = lockstep(a, dec, path_csv, work, "gnss-0.5s+bus-off", 110, lambda k: ODO if 30 <= k < 35 else ALL,
                      lambda k: k == 60 and cansend("20000040#0000000000000000"))
    if len(st) > 105:
        dr = [k for k in range(len(st)) if int(st[k]["Verdict"]) == 2]
        to = [k for k in range(len(st)) if int(st[k]["FaultFlags"]) & 1]
        # steps 30, 31: between fixes (the last fix younger than the 300 ms timeout): Trusted
        check(set(range(32, 35)) <= set(dr) and not {30, 31} & set(dr) and
              all(int(st[k]["DriftReasons"]) & 16 for k in range(32, 35)),
              f"gnss-0.5s: steps between fixes in 30, 31, dead reckoning (Verdict 2, DriftReasons bit 4) in "
              f"steps 32..34 (DR steps {dr[:8]})")
        check(to and to[0] == 32 and max(to) <= 34, f"gnss-0.5s: FaultFlags bit 0 (GNSS timeout) from the 3rd "
                                                    f"silent period on (steps {to})")
        back = first(st, lambda s: int(s["Verdict"]) == 1, 35)
        check(back is not None and back <= 36 and not any(int(s["SafeStopRequest"]) for s in st[:60]),
              f"gnss-0.5s: trusted again at step {back}, no safe stop before the bus-off")
        ss = first(st, lambda s: int(s["SafeStopRequest"]) == 1)
        hb = [s["hb"] for s in st if "hb" in s]
        check(ss == 60 and all(int(s["SafeStopRequest"]) == 1 and int(s["Verdict"]) == 3 for s in st[ss:])
              and fc.get("bus_off") == 1 and fc.get("safe_stops") == 1,
              f"bus-off error frame after step 60's inputs: safe stop latched at step {ss} and held, "
              f"bus_off {fc.get('bus_off')}, safe_stops {fc.get('safe_stops')}")
        check(hb and int(hb[0]["BusOffCount"]) == 0 and int(hb[-1]["BusOffCount"]) == 1 and int(hb[-1]["EcuState"]) == 3,
              f"bus-off: Heartbeat BusOffCount {[int(h['BusOffCount']) for h in hb]}, EcuState "
              f"{int(hb[-1]['EcuState']) if hb else '-'} (3 = SafeStop)")
        ramp = [s["speed"] for s in st[ss:] if "speed" in s] if ss is not None else []
        check(ramp and ramp[-1] == 0 and all(abs((ramp[i] - ramp[i + 1]) - min(0.2, ramp[i])) < 0.011
                                             for i in range(len(ramp) - 1)),
              f"bus-off: speed ramps to 0 at 2 m/s^2 ({ramp[0] if ramp else '-'} -> {ramp[-1] if ramp else '-'} m/s)")

    # GNSS silent 3 s (steps 30..59) and for good (30..): the 3 s dead-reckoning budget.
    for name, on in (("gnss-3s", lambda k: ODO if 30 <= k < 60 else ALL), ("gnss-forever", lambda k: ODO if k >= 30 else ALL)):
        st, fc = lockstep(a, dec, path_csv, work, name, 105, on)
        if len(st) > 100:
            ss = first(st, lambda s: int(s["SafeStopRequest"]) == 1)
            print(f"     {name}: safe stop from step {ss} (silent from 30), DriftReasons {int(st[ss]['DriftReasons']) if ss else '-'}")
            check(ss is not None and int(st[ss]["DriftReasons"]) & 64 and int(st[ss]["Verdict"]) == 3 and ss == 59,
                  f"{name}: safe stop (Verdict 3, DriftReasons bit 6) in the 30th silent step: the 3 s budget "
                  f"(step {ss})")
            check(all(int(s["SafeStopRequest"]) == 1 for s in st[ss:]), f"{name}: the safe stop stays latched")
            ramp = [s["speed"] for s in st[ss:] if "speed" in s]
            check(all(abs((ramp[i] - ramp[i + 1]) - min(0.2, ramp[i])) < 0.011 for i in range(len(ramp) - 1)) and ramp[-1] == 0,
                  f"{name}: speed ramps to 0 at 2 m/s^2 ({ramp[0]:.2f} -> {ramp[-1]:.2f} m/s in {len(ramp)} steps)")

    # Odometry silent from step 30 (GNSS keeps coming).
    st, fc = lockstep(a, dec, path_csv, work, "odometry-silent", 78, lambda k: GNSS if k >= 30 else ALL)
    if len(st) > 75:
        to = first(st, lambda s: int(s["FaultFlags"]) & 2)
        ss = first(st, lambda s: int(s["SafeStopRequest"]) == 1)
        check(to == 32 and ss == to and int(st[ss]["Verdict"]) == 3,
              f"odometry-silent: FaultFlags bit 1 at step {to} (3rd silent period) and a safe stop at once (step {ss})")
        ramp = [s["speed"] for s in st[ss:] if "speed" in s]
        check(ramp and ramp[-1] == 0 and all(abs((ramp[i] - ramp[i + 1]) - min(0.2, ramp[i])) < 0.011
                                             for i in range(len(ramp) - 1)),
              f"odometry-silent: speed ramps to 0 at 2 m/s^2 ({ramp[0]:.2f} -> {ramp[-1]:.2f} m/s)")


# --- SIL over vcan0 equals SIL in-process with the CAN rounding ---------------------------------
def equality(a, dec, path_csv, work):
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import compare_runs
    log = os.path.join(a.log_dir or work, "sil-paper-vcan0.candump")
    failures, lines = compare_runs.equality(a.sim, "paper", IFACE, log, a.dbc, 1e-9)
    for ln in lines:
        print("     " + ln, flush=True)
    for f in failures[:20]:
        print("     " + f, flush=True)
    check(not failures, f"equality: paper suite over {IFACE} (lmpc-ecu --lockstep) equals --direct --quantize can to 1e-9; "
                        f"candump log decodes with canmatrix")


# --- the fault suite over vcan0 -------------------------------------------------------------------
def faults(a, dec, path_csv, work):
    script = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "faults", "check_faults.py")
    out = subprocess.run([sys.executable, script, "--sim", a.sim, "--bus", IFACE], capture_output=True, text=True)
    lines = out.stdout.strip().split("\n")
    for ln in lines:
        if ln.startswith(("FAIL", "GAP", "     ")) or ln == lines[-1] or " runs, " in ln:
            print("     " + ln.strip(), flush=True)
    if out.returncode != 0 and out.stderr:
        print("     " + out.stderr.strip()[-1500:], flush=True)
    check(out.returncode == 0, f"faults: tools/sil --suite faults --bus {IFACE} (lmpc-ecu as a process): every "
                               f"reaction as documented, no command-limit violation, every run equal to the loopback run")


# --- replay a SIL run with canplayer -------------------------------------------------------------
def replay(a, dec, path_csv, work):
    rec = os.path.join(work, "sil.candump")
    subprocess.run([a.sim, "--path", path_csv, "--controller", "lmpc", "--drift", "step:1:2:10:10", "--duration", "4",
                    "--bus", IFACE, "--candump", rec, "--json"], check=True, capture_output=True)
    lines = open(rec).read().split("\n")[:-1]
    ins = os.path.join(work, "sil-inputs.candump")
    with open(ins, "w") as f:
        f.writelines(ln + "\n" for ln in lines if ln.split()[2][:3] in ("100", "101", "102", "1F0"))
    recorded = [ln.split()[2] for ln in lines if ln.split()[2][:3] not in ("100", "101", "102", "1F0")]
    ecu = Ecu(a.ecu, path_csv, ["--lockstep", "--auto-engage", "--speed-kmh", "30"], work, "replay")
    cap_path = os.path.join(work, "replay.candump")
    # The ECU's command, status, heartbeat, diagnostic and model frames (0x200-0x201, 0x300-0x302,
    # 0x304): what the SIL's bus link reads and so recorded; RouteStatus (0x303) it does not read.
    cap = subprocess.Popen(["candump", "-L", IFACE + ",200:7FE,300:7FE,302:7FF,304:7FF"], stdout=open(cap_path, "w"))
    time.sleep(0.3)
    subprocess.run(["canplayer", "-I", ins], check=True)
    time.sleep(1.0)
    rc, fc, text = ecu.stop()
    time.sleep(0.3)
    cap.send_signal(signal.SIGINT)
    cap.wait(5)
    got = [ln.split()[2] for ln in open(cap_path) if ln.strip()]

    def strip(fr):  # StepTime and the overrun flag are wall time: compare everything else
        cid, data = fr.split("#")
        if cid == "300":
            _, _, v = dec(0x300, bytes.fromhex(data))
            v.pop("StepTime"), v.pop("Crc")
            v["FaultFlags"] = int(v["FaultFlags"]) & ~0x10
            return cid, tuple(sorted(v.items()))
        return fr
    diff = [(i, x, y) for i, (x, y) in enumerate(zip(got, recorded)) if strip(x) != strip(y)]
    same = len(got) == len(recorded) and not diff
    if diff:
        print(f"     {len(diff)} differ, first: frame {diff[0][0]} replayed {diff[0][1]} recorded {diff[0][2]}", flush=True)
    check(same and rc == 0, f"replay: canplayer's {sum(1 for _ in open(ins))} input frames gave the recorded "
                            f"{len(recorded)} output frames again ({len(got)} captured; StepTime and overrun flag excepted)")


# --- lifecycle: a vehicle of its own, the DBC only, periodic lmpc-ecu --rt ----------------------
def load_vehicle_example():
    """tools/vehicle-example (no .py suffix) as a module: the documented vehicle side."""
    import importlib.machinery
    import importlib.util
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "tools", "vehicle-example")
    loader = importlib.machinery.SourceFileLoader("vehicle_example", path)
    spec = importlib.util.spec_from_loader("vehicle_example", loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def lifecycle(a, dec, path_csv, work):
    """Standby without VehicleRequest; refused 30 m off and facing backwards; Ready without a
    command until Engage; DriverOverride stops the commands within one period; a lost request is a
    latched stop that ResetSafeStop clears at a standstill only; SIGTERM while driving ramps to
    standstill, sends Released and exits 0. Judged by the frames' kernel stamps, not wall time."""
    vx = load_vehicle_example()
    ecu = Ecu(a.ecu, path_csv, ["--rt", "--speed-kmh", "15", "--route-id", "9"], work, "lifecycle")
    veh = vx.Vehicle(a.dbc, IFACE, vx.Car(30.0, 30.0, 0.0))  # 30 m left of the path
    nr = lambda d: int(d["NotReadyReasons"])  # noqa: E731
    veh.send_request = False
    veh.start()
    d0 = veh.wait_diag(lambda d: nr(d) & 0x10 and int(d["EcuState"]) == 1, 10)
    check(d0 is not None, f"lifecycle: without VehicleRequest Standby with NotReadyReasons bit 4 ({d0})")
    veh.send_request = True
    time.sleep(0.5)
    veh.request["Engage"] = 1  # an edge (0 -> 1) while 30 m off: refused
    time.sleep(0.5)
    off = veh.wait_diag(lambda d: nr(d) & 0x04, 3)
    check(off is not None and not nr(off) & 0x08 and abs(off["LateralError"] - 30.0) < 0.1 and off["RouteId"] == 9,
          f"lifecycle: 30 m off the path: NotReadyReasons bit 2 (not 3), LateralError 30 m on the bus ({off})")
    veh.request["Engage"] = 0
    veh.car.place(30.0, 0.0, math.pi)  # on the path, facing backwards
    time.sleep(0.5)
    veh.request["Engage"] = 1
    time.sleep(0.5)
    back = veh.wait_diag(lambda d: nr(d) & 0x08, 3)
    check(back is not None and not nr(back) & 0x04 and abs(abs(back["HeadingError"]) - math.pi) < 0.01,
          f"lifecycle: facing backwards on the path: NotReadyReasons bit 3 (not 2), HeadingError pi ({back})")
    veh.request["Engage"] = 0
    veh.car.place(0.0, 0.0, 0.0)  # on the path, along it, at rest
    ready = veh.wait_diag(lambda d: int(d["EcuState"]) == 6 and nr(d) == 0, 3)
    time.sleep(1.5)  # Ready, Engage 0: no command may come
    t_engage = time.time()
    veh.request["Engage"] = 1
    eng = veh.wait_diag(lambda d: int(d["EcuState"]) == 2, 3)
    with veh.lock:
        early = [e for e in veh.log if e[1] in ("SteeringCommand", "SpeedCommand") and e[0] < t_engage]
    check(ready is not None and eng is not None and not early,
          f"lifecycle: Ready with Engage 0 for 1.5 s and no command frame before Engage ({len(early)} early); "
          f"Active after the edge")
    time.sleep(6)  # driving
    v_drive = veh.car.v
    veh.request["DriverOverride"] = 1
    veh.car.driver_v = veh.car.v  # the driver holds the speed
    t_ov, deadline = None, time.monotonic() + 2
    while t_ov is None and time.monotonic() < deadline:  # the first request that carried it
        time.sleep(0.02)
        with veh.lock:
            t_ov = next((e[0] for e in veh.log if e[1] == "tx" and e[2]["DriverOverride"] == 1), None)
    ov = veh.wait_diag(lambda d: nr(d) & 0x20 and int(d["EcuState"]) == 1, 3)
    time.sleep(1.0)
    with veh.lock:
        after = [e[0] - t_ov for e in veh.log if e[1] in ("SteeringCommand", "SpeedCommand") and e[0] > t_ov]
    check(ov is not None and v_drive > 1.0 and len(after) <= 2 and all(dt <= T for dt in after),
          f"lifecycle: DriverOverride at {v_drive:.1f} m/s: Standby with bit 5, command frames after it "
          f"{[round(x, 3) for x in after]} s (at most the step in progress, within one period)")
    veh.request["DriverOverride"] = 0
    veh.request["Engage"] = 0
    veh.wait_diag(lambda d: int(d["EcuState"]) == 6, 3)
    veh.request["Engage"] = 1
    eng2 = veh.wait_diag(lambda d: int(d["EcuState"]) == 2, 3)
    # SpeedLimit at run time: 1.5 m/s caps the reference; judged over the last second of 3.5 s.
    v_lim0 = veh.car.v
    veh.request["SpeedLimit"] = 1.5
    time.sleep(3.5)
    lim_diag = veh.diag
    t_lim = time.time() - 1.0
    with veh.lock:
        capped = [e[2]["SpeedCmd"] for e in veh.log if e[1] == "SpeedCommand" and e[2] and e[0] > t_lim]
    veh.request["SpeedLimit"] = 80
    check(eng2 is not None and v_lim0 > 1.8 and lim_diag is not None and lim_diag["SpeedLimited"] == 1 and
          len(capped) >= 5 and max(capped) <= 1.5 + 0.005,
          f"lifecycle: SpeedLimit 1.5 m/s from {v_lim0:.2f} m/s: SpeedLimited, speed commands of the last second "
          f"{min(capped, default=0):.2f}..{max(capped, default=0):.2f} m/s")
    time.sleep(1)
    # A lost VehicleRequest (5 periods) while engaged: controlled stop, latched.
    veh.send_request = False
    time.sleep(0.5)
    veh.send_request = True
    stop = veh.wait_diag(lambda d: int(d["EcuState"]) == 3 and nr(d) & 0x40, 3)
    time.sleep(0.3)
    v_reset = veh.car.v
    veh.request["ResetSafeStop"] = 1  # while moving: refused
    time.sleep(0.5)
    still = veh.diag
    veh.request["ResetSafeStop"] = 0
    check(stop is not None and v_reset > 0.3 and still is not None and nr(still) & 0x40 and
          int(still["EcuState"]) == 3,
          f"lifecycle: VehicleRequest lost 0.5 s while engaged: SafeStop latched (bit 6); ResetSafeStop at "
          f"{v_reset:.2f} m/s refused (still {still and int(still['EcuState'])})")
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and (veh.car.v > 0.02 or veh.car.v_cmd > 0):
        time.sleep(0.1)
    time.sleep(0.3)
    veh.request["ResetSafeStop"] = 1  # at a standstill: clears the latch
    cleared = veh.wait_diag(lambda d: not nr(d) & 0x40, 3)
    veh.request["ResetSafeStop"] = 0
    check(cleared is not None and int(cleared["EcuState"]) in (1, 6),
          f"lifecycle: ResetSafeStop at a standstill ({veh.car.v:.3f} m/s) cleared the latch ({cleared})")
    veh.request["Engage"] = 0
    veh.wait_diag(lambda d: int(d["EcuState"]) == 6, 3)
    veh.request["Engage"] = 1
    eng3 = veh.wait_diag(lambda d: int(d["EcuState"]) == 2, 3)
    time.sleep(4)
    v_term = veh.car.v
    t_term = time.time()
    rc, counters, text = ecu.stop()  # SIGTERM while driving; the vehicle keeps following
    time.sleep(0.5)
    veh.stop()
    with veh.lock:
        log = list(veh.log)
    speeds = [e[2]["SpeedCmd"] for e in log if e[1] == "SpeedCommand" and e[2] and e[0] > t_term]
    released = [e[0] for e in log if e[1] == "Heartbeat" and e[2] and int(e[2]["EcuState"]) == 7]
    last_cmd = max((e[0] for e in log if e[1] in ("SteeringCommand", "SpeedCommand")), default=0)
    check(eng3 is not None and v_term > 0.5 and rc == 0 and speeds and speeds[-1] == 0 and
          all(b <= a_ + 1e-9 for a_, b in zip(speeds, speeds[1:])) and len(released) == 1 and released[0] > last_cmd,
          f"lifecycle: SIGTERM at {v_term:.2f} m/s: speed command ramped {speeds[:1]} -> {speeds[-1:]} without rising, "
          f"then Heartbeat Released ({len(released)}), then exit {rc} (0: standstill)")
    print("     counters: " + " ".join(f"{k} {v}" for k, v in counters.items() if v), flush=True)
    check(counters.get("engage_refused", 0) >= 2 and counters.get("driver_overrides") == 1 and
          counters.get("request_timeouts") == 1 and counters.get("reset_refused", 0) >= 1 and
          counters.get("safe_stop_resets") == 1 and "VehicleRequest lost while engaged" in text,
          "lifecycle: counted: engage_refused >= 2, driver_overrides 1, request_timeouts 1, reset_refused >= 1, "
          "safe_stop_resets 1; the cause logged")
    # Every command inside the limits, per engagement (a new one starts from the measurements).
    segments, cur, prev_t = [], [], None
    for e in log:
        if e[1] == "SpeedCommand" and e[2]:
            if prev_t is not None and e[0] - prev_t > 0.25:
                segments.append(cur)
                cur = []
            cur.append({"speed": e[2]["SpeedCmd"]})
            prev_t = e[0]
        elif e[1] == "SteeringCommand" and e[2] and cur is not None:
            cur.append({"steer": e[2]["SteerAngleCmd"]})
    segments.append(cur)
    sets = []
    for seg in segments:
        s, pend = [], {}
        for x in seg:
            pend.update(x)
            if "speed" in pend and "steer" in pend:
                s.append(pend)
                pend = {}
        sets.append(s)
    for i, s in enumerate(sets):
        check_limits(s, f"lifecycle: engagement {i + 1}")
    bad = [e for e in log if e[1] is not None and e[1] != "tx" and e[2] is None]
    check(not bad, f"lifecycle: every frame from the ECU passed its CRC ({len(log)} logged)")

    # SIGTERM with wheels that never report a standstill: the ramp, the 3 s hold, Released, exit 6.
    ecu = Ecu(a.ecu, path_csv, ["--rt", "--speed-kmh", "15"], work, "lifecycle-hold")
    veh = vx.Vehicle(a.dbc, IFACE, vx.Car(0.0, 0.0, 0.0))
    veh.start()
    veh.wait_diag(lambda d: int(d["EcuState"]) == 6, 10)
    veh.request["Engage"] = 1
    eng = veh.wait_diag(lambda d: int(d["EcuState"]) == 2, 3)
    time.sleep(3)
    veh.odometry_speed = 1.0
    t0 = time.monotonic()
    rc, counters, text = ecu.stop()
    t_exit = time.monotonic() - t0
    time.sleep(0.3)
    veh.stop()
    released = [e for e in veh.log if e[1] == "Heartbeat" and e[2] and int(e[2]["EcuState"]) == 7]
    check(eng is not None and rc == 6 and released and 3.0 <= t_exit < 6.0 and
          "no standstill measured within the hold time" in text,
          f"lifecycle: SIGTERM while the wheels report 1 m/s: Released ({len(released)}), exit {rc} (6) "
          f"{t_exit:.2f} s after the signal (the ramp and the 3 s hold)")


# --- routes: tools/send-route against periodic lmpc-ecu --rt, the vehicle of tools/vehicle-example --
SEND_ROUTE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "tools", "send-route")


def send_route(a, csv, *args):
    """tools/send-route as a process, niced (on a one-CPU guest its imports, seconds of CPU, would
    starve this process's vehicle thread of its 10 Hz inputs); the Popen and a list for its output."""
    p = subprocess.Popen(["nice", "-n", "19", sys.executable, SEND_ROUTE, csv, "--dbc", a.dbc, "--channel", IFACE,
                          *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return p


def finish(p, timeout_s):
    try:
        out, _ = p.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        p.kill()
        out, _ = p.communicate()
    return p.returncode, "\n".join(ln for ln in out.splitlines() if "is not supported" not in ln).strip()


def routes(a, dec, path_csv, work, stream=False):
    """A route sent with tools/send-route while driving is followed from the next step; corrupted
    transfers (checksum, a segment's CRC) are refused, reported and the old route kept; a route
    longer than the window streams in windows to its end, where the car stops."""
    vx = load_vehicle_example()
    ecu = Ecu(a.ecu, path_csv, ["--rt", "--speed-kmh", "30", "--route-id", "9"], work, "routes")
    veh = vx.Vehicle(a.dbc, IFACE, vx.Car(0.0, 0.0, 0.0))
    veh.start()
    veh.wait_diag(lambda d: int(d["EcuState"]) == 6, 10)
    time.sleep(0.5)
    veh.request["Engage"] = 1
    eng = veh.wait_diag(lambda d: int(d["EcuState"]) == 2, 3)
    time.sleep(3)
    x0 = veh.car.antenna()[0]
    side = os.path.join(work, "side.csv")
    with open(side, "w") as f:  # 1.5 m to the left of the path, from 20 m behind the car
        f.write("x_m,y_m\n")
        f.writelines(f"{x0 - 20 + i:.1f},1.5\n" for i in range(600))
    rc, out = finish(send_route(a, side, "--route-id", "12"), 120)
    with veh.lock:
        diags = [e for e in veh.log if e[1] == "ControllerDiag" and e[2]]
    k12 = next((k for k, e in enumerate(diags) if e[2]["RouteId"] == 12), None)
    first, before = (diags[k12][2], diags[k12 - 1][2]) if k12 else (None, None)
    check(eng is not None and rc == 0 and "accepted" in out and first is not None and
          abs(first["LateralError"] - (before["LateralError"] - 1.5)) < 0.1,
          f"routes: send-route while driving at {veh.car.v:.1f} m/s: {out!r}; the first ControllerDiag with "
          f"RouteId 12 measures to the new route: LateralError {first and round(first['LateralError'], 3)} m, "
          f"the step before {before and round(before['LateralError'], 3)} m to route 9")
    time.sleep(6)
    ys = []
    for _ in range(10):
        time.sleep(0.1)
        ys.append(veh.car.antenna()[1])
    print(f"     on route 12 (y 1.5 m) 6 s after the swap: y {min(ys):.3f}..{max(ys):.3f} m", flush=True)
    # Corrupted transfers, tools/send-route's own code in this process (no second import).
    sr = importlib_load("send_route", SEND_ROUTE)
    tx = sr.RouteSender(a.dbc, IFACE)
    x1 = veh.car.antenna()[0]
    bad = [(x1 - 20 + i, 5.0, 8.0) for i in range(300)]
    verdicts = []
    for rid, how in ((13, "checksum"), (14, "segment")):
        n0 = tx.transfers()
        tx.transfer(bad, rid, corrupt=how)
        ok, st = tx.wait_verdict(n0, 5)
        verdicts.append((ok, st and sr.REFUSALS.get(int(st["LastRefusal"]))))
    time.sleep(1)
    d = veh.diag
    y_kept = veh.car.antenna()[1]
    check(verdicts == [(False, "Checksum"), (False, "BadE2e")] and d is not None and d["RouteId"] == 12 and
          abs(d["LateralError"] - (y_kept - 1.5)) < abs(d["LateralError"] - (y_kept - 5.0)),
          f"routes: corrupted transfers refused {verdicts}; route 12 kept: RouteId {d and d['RouteId']}, LateralError "
          f"{d and round(d['LateralError'], 3)} m at y {y_kept:.3f} m (to route 12 at 1.5 m, not route 13 at 5 m)")
    windows = 0
    if stream:
        windows = routes_stream(veh, tx, sr, work)
    rc, counters, text = ecu.stop()
    veh.stop()
    tx.bus.shutdown()
    print("     counters: " + " ".join(f"{k} {v}" for k, v in counters.items() if v), flush=True)
    print("     " + "\n     ".join(ln for ln in text.splitlines() if "route" in ln or "state" in ln), flush=True)
    check(counters.get("route_refused_checksum") == 1 and counters.get("route_refused_e2e") == 1 and
          counters.get("routes_accepted", 0) == 1 + windows and "route transfer 13 refused: Checksum" in text,
          "routes: counted (route_refused_checksum 1, route_refused_e2e 1, routes_accepted 1 + windows), logged")


def routes_stream_part(a, dec, path_csv, work):
    """Part `routes-stream`: the stream on an ECU of its own (not after the routes part's swaps
    and corruptions, whose state a stream would inherit), engaged at 30 km/h on the start-up path,
    then held at SpeedLimit 5 m/s while 250 m stream in (routes_stream)."""
    vx = load_vehicle_example()
    ecu = Ecu(a.ecu, path_csv, ["--rt", "--speed-kmh", "30", "--route-id", "9"], work, "routes-stream")
    veh = vx.Vehicle(a.dbc, IFACE, vx.Car(0.0, 0.0, 0.0))
    veh.start()
    veh.wait_diag(lambda d: int(d["EcuState"]) == 6, 10)
    time.sleep(0.5)
    veh.request["Engage"] = 1
    eng = veh.wait_diag(lambda d: int(d["EcuState"]) == 2, 3)
    time.sleep(3)
    sr = importlib_load("send_route", SEND_ROUTE)
    tx = sr.RouteSender(a.dbc, IFACE)
    windows = routes_stream(veh, tx, sr, work, a.stream_m) if eng is not None else 0
    rc, counters, text = ecu.stop()
    veh.stop()
    tx.bus.shutdown()
    print("     " + "\n     ".join(ln for ln in text.splitlines() if "state" in ln or "late" in ln)[:1500], flush=True)
    check(eng is not None and counters.get("routes_accepted", 0) == windows and counters.get("safe_stops", 0) <= 1,
          f"routes-stream: engaged {eng is not None}; routes_accepted {counters.get('routes_accepted')} = windows "
          f"{windows}; safe_stops {counters.get('safe_stops')} (1: the SIGTERM at the end)")


def routes_stream(veh, tx, sr, work, length_m=250.0):
    """Streaming: length_m (250 m in CI) in windows of 60 points (1 m apart) to the route's end, stopped there.
    Part `routes-stream`, in the CI boot again: it had been left out after the in-guest sender fell
    behind the car in 2 of 2 full-suite boots (then at 8.33 m/s, next window at 30 m left, 1 ms
    between frames, after the routes part's swaps); on its own ECU at SpeedLimit 5 m/s, the next
    window at 40 m left and no sleeps between frames it passed 3 of 3 boots (`tools/vcan-run
    --timeout 900 -- python3 tests/sil/bus/vcan_clients.py ... --only routes-stream`), the least
    WindowAhead 38-39 m. The in-process loop test AppRouteSwap streams 8 km. Returns the windows
    accepted."""
    x2, y2 = veh.car.antenna()
    long_csv = os.path.join(work, "long.csv")
    pts = [(x2 - 10 + i, y2 + 2.0 * math.sin(i / 40.0)) for i in range(int(length_m))]
    with open(long_csv, "w") as f:
        f.writelines(f"{x:.3f},{y:.3f}\n" for x, y in pts)
    # tools/send-route's stream() in this process: a niced process on the slow guest answers
    # RouteStatus too late to keep a window ahead of the car.
    import argparse as ap_
    import contextlib
    import io
    # Margin on a loaded one-vCPU guest: the car at VehicleRequest.SpeedLimit 5 m/s while it
    # streams, the next window asked for 40 m before the window's end (8 s at 5 m/s), and the
    # window's 63 frames sent without sleeps (the ECU reads up to 256 a period): the sender is
    # paced by RouteStatus alone (Transfers for the verdict, WindowAhead for the next window).
    veh.request["SpeedLimit"] = 5.0
    with veh.lock:
        k0 = len(veh.log)
    ns = ap_.Namespace(window_points=60, lookahead_m=40, behind_m=10, route_id=15, corrupt=None, frame_gap_ms=0.0,
                       timeout_s=20)
    res, buf = [], io.StringIO()

    def streamer():
        with contextlib.redirect_stdout(buf):
            res.append(sr.stream(tx, [(x, y, 30 / 3.6) for x, y in pts], ns))
    th = threading.Thread(target=streamer, daemon=True)
    th.start()
    end = veh.wait_diag(lambda d: int(d["EcuState"]) == 5, max(90.0, length_m / 5.0 + 90.0))  # 5 m/s
    th.join(30)
    # redirect_stdout is process-wide: while the sender still runs, this thread's lines would go
    # to its buffer.
    sys.stdout = sys.__stdout__
    rc_w, out_w = (res[0] if res else None), buf.getvalue()
    ex, ey = veh.car.antenna()
    gap = math.hypot(ex - pts[-1][0], ey - pts[-1][1])
    windows = out_w.count("accepted")
    veh.request["SpeedLimit"] = 80
    with veh.lock:
        log = veh.log[k0:]
    # The margin the sender kept: the least route left ahead of the car in the window in force
    # while the car was more than 70 m (a window and the behind part) from the route's end, where
    # the window in force always had a successor to come.
    total = sum(math.hypot(q[0] - p[0], q[1] - p[1]) for p, q in zip(pts, pts[1:]))
    ahead = [e[2]["WindowAhead"] for e in log if e[1] == "RouteStatus" and e[2] and int(e[2]["RouteId"]) == 15 and
             e[2]["Progress"] < total - 70]
    print(f"     stream: least WindowAhead {min(ahead, default=float('nan'))} m over {len(ahead)} RouteStatus "
          f"(car more than 70 m from the end)", flush=True)
    print("     " + out_w.strip().replace("\n", "\n     "), flush=True)
    check(rc_w == 0 and windows >= 4 and end is not None and end["RouteId"] == 15 and gap < 2.0,
          f"routes: {len(pts)} m streamed in {windows} windows of 60 points (exit {rc_w}), RouteComplete "
          f"{end is not None} at the end, {gap:.2f} m from its last point")
    return windows


def routes_none(a, dec, path_csv, work):
    """lmpc-ecu without --path: Standby with NotReadyReasons bit 2 and RouteStatus.NoRoute 1, no
    command frame (an Engage edge is refused), until a route sent over CAN is adopted; then Ready,
    engaged by Engage, on the route."""
    vx = load_vehicle_example()
    ecu = Ecu(a.ecu, None, ["--rt", "--speed-kmh", "20"], work, "routes-none")
    veh = vx.Vehicle(a.dbc, IFACE, vx.Car(0.0, 0.0, 0.0))
    veh.start()
    sb = veh.wait_diag(lambda d: int(d["EcuState"]) == 1 and int(d["NotReadyReasons"]) & 4, 10)
    time.sleep(1.0)
    veh.request["Engage"] = 1  # refused: no route
    time.sleep(1.0)
    veh.request["Engage"] = 0
    time.sleep(0.5)
    with veh.lock:
        before = list(veh.log)
    states = {int(e[2]["EcuState"]) for e in before if e[1] == "ControllerDiag" and e[2]}
    nst = [e[2] for e in before if e[1] == "RouteStatus" and e[2]]
    cmds = sum(1 for e in before if e[1] in ("SteeringCommand", "SpeedCommand"))
    check(sb is not None and states == {1} and cmds == 0 and nst and all(int(s["NoRoute"]) == 1 for s in nst),
          f"routes-none: without --path: EcuState {sorted(states)} (Standby only), NotReadyReasons "
          f"{sb and int(sb['NotReadyReasons'])}, {len(nst)} RouteStatus all NoRoute 1, {cmds} command frames "
          f"(an Engage edge was sent)")
    sr = importlib_load("send_route", SEND_ROUTE)
    tx = sr.RouteSender(a.dbc, IFACE)
    n0 = tx.transfers()
    tx.transfer([(-20.0 + i, 0.0, 20 / 3.6) for i in range(400)], 21)
    ok, st = tx.wait_verdict(n0, 10)
    ready = veh.wait_diag(lambda d: int(d["EcuState"]) == 6, 5)
    veh.request["Engage"] = 1
    eng = veh.wait_diag(lambda d: int(d["EcuState"]) == 2, 3)
    time.sleep(4)
    ax, ay = veh.car.antenna()
    st2 = tx.poll(0.5)
    rc, counters, text = ecu.stop()
    veh.stop()
    tx.bus.shutdown()
    check(ok and ready is not None and ready["RouteId"] == 21 and eng is not None and st2 is not None and
          int(st2["NoRoute"]) == 0 and int(st2["RouteId"]) == 21 and ax > 2 and abs(ay) < 0.1 and
          counters.get("engage_refused", 0) >= 1 and "no route yet" in text,
          f"routes-none: route 21 accepted {ok}, then Ready {ready is not None}, engaged {eng is not None}; "
          f"RouteStatus NoRoute {st2 and int(st2['NoRoute'])} RouteId {st2 and int(st2['RouteId'])}; car at "
          f"x {ax:.1f} y {ay:.3f} m; engage_refused {counters.get('engage_refused')}")


def routes_reanchor(a, dec, path_csv, work):
    """A re-anchored GNSS frame paired with its route (docs/can.md, "Frame epochs"): driving at
    30 km/h on the start-up route (epoch 0), the GNSS node moves its origin by (300, -50) m and
    sends FrameEpoch 1; then tools/send-route's code sends the same line in the new frame with
    FrameEpoch 1. No drift verdict, no safe stop, no step in the steering command."""
    vx = load_vehicle_example()
    ecu = Ecu(a.ecu, path_csv, ["--rt", "--speed-kmh", "30", "--route-id", "9"], work, "routes-reanchor")
    veh = vx.Vehicle(a.dbc, IFACE, vx.Car(0.0, 0.0, 0.0))
    veh.start()
    veh.wait_diag(lambda d: int(d["EcuState"]) == 6, 10)
    time.sleep(0.5)
    veh.request["Engage"] = 1
    eng = veh.wait_diag(lambda d: int(d["EcuState"]) == 2, 3)
    time.sleep(4)
    sr = importlib_load("send_route", SEND_ROUTE)
    tx = sr.RouteSender(a.dbc, IFACE)
    with veh.lock:
        k0 = len(veh.log)
    ox, oy = 300.0, -50.0
    veh.gnss_frame = (ox, oy, 1)  # the GNSS node re-anchors
    time.sleep(0.3)
    x0 = veh.car.antenna()[0]
    n0 = tx.transfers()
    tx.transfer([(x0 - 20 + i - ox, 0.0 - oy, 30 / 3.6) for i in range(600)], 22, frame_epoch=1)
    ok, st = tx.wait_verdict(n0, 10)
    time.sleep(5)
    ys = [veh.car.antenna()[1]]
    t_stop = time.time()  # the log's stamps are the socket's (wall clock): before the SIGTERM ramp
    rc, counters, text = ecu.stop()
    veh.stop()
    tx.bus.shutdown()
    with veh.lock:
        after = [e for e in veh.log[k0:] if e[0] < t_stop]
    verdicts = {int(e[2]["Verdict"]) for e in after if e[1] == "ControllerStatus" and e[2]}
    states = [int(e[2]["EcuState"]) for e in after if e[1] == "ControllerDiag" and e[2]]
    ids = [int(e[2]["RouteId"]) for e in after if e[1] == "ControllerDiag" and e[2]]
    steer = [e[2]["SteerAngleCmd"] for e in after if e[1] == "SteeringCommand" and e[2]]
    step = max((abs(b - c) for b, c in zip(steer, steer[1:])), default=float("nan"))
    active = states
    st_after = [e[2] for e in after if e[1] == "ControllerStatus" and e[2]]
    with veh.lock:
        pre = {int(e[2]["Verdict"]) for e in veh.log[:k0] if e[1] == "ControllerStatus" and e[2]}
    print(f"     Verdicts before the switch (engaged on route 9): {sorted(pre)}", flush=True)
    bad = next((k for k, s in enumerate(st_after) if int(s["Verdict"]) != 1), None)
    if bad is not None:
        s = st_after[bad]
        print(f"     first ControllerStatus not Trusted: {bad} of {len(st_after)} after the switch, Verdict "
              f"{int(s['Verdict'])} DriftReasons {int(s['DriftReasons'])} DeadReckoningTime "
              f"{s['DeadReckoningTime']} FaultFlags {int(s['FaultFlags'])}", flush=True)
    print("     " + "\n     ".join(ln for ln in text.splitlines() if "late" in ln or "route" in ln)[:1500], flush=True)
    check(eng is not None and ok and 22 in ids and verdicts == {1} and all(s == 2 for s in active) and
          step < 0.01 and abs(ys[0]) < 0.1 and
          counters.get("frame_reanchors") == 1 and counters.get("frame_moves") == 1 and
          counters.get("frame_epoch_unpaired", 0) == 0,
          f"routes-reanchor: GNSS frame moved by ({ox}, {oy}) m, epoch 1; route 22 in that frame accepted {ok}; "
          f"after it: Verdicts {sorted(verdicts)}, EcuState Active throughout {all(s == 2 for s in active)}, "
          f"largest steering step {step:.4f} rad, car y {ys[0]:.3f} m; frame_reanchors "
          f"{counters.get('frame_reanchors')} frame_moves {counters.get('frame_moves')} frame_epoch_unpaired "
          f"{counters.get('frame_epoch_unpaired')}")


def importlib_load(name, path):
    import importlib.machinery
    import importlib.util
    loader = importlib.machinery.SourceFileLoader(name, path)
    mod = importlib.util.module_from_spec(importlib.util.spec_from_loader(name, loader))
    loader.exec_module(mod)
    return mod

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ecu", required=True)
    ap.add_argument("--sim", required=True)
    ap.add_argument("--dbc", required=True)
    ap.add_argument("--only", default="equality,periodic,outages,replay,faults,lifecycle,routes,routes-stream,routes-none,routes-reanchor")
    ap.add_argument("--log-dir", help="keep the paper suite's candump log here")
    ap.add_argument("--stream-m", type=float, default=250.0,
                    help="routes-stream: length of the streamed route, m (250 in CI; the 8 km long run of "
                         "docs/can.md takes about 30 min at 5 m/s)")
    a = ap.parse_args()
    dec = Decoder(a.dbc)
    print(f"     python-can and canmatrix imported in {T_IMPORT:.1f} s", flush=True)
    with tempfile.TemporaryDirectory(prefix="lmpc-vcan-") as work:
        path_csv = os.path.join(work, "path.csv")
        with open(path_csv, "w") as f:  # straight along x, 800 m
            f.write("x_m,y_m\n")
            f.writelines(f"{0.5 * i:.1f},0\n" for i in range(-40, 1600))
        for part in a.only.split(","):
            t0 = time.monotonic()
            {"equality": equality, "periodic": periodic, "outages": outages, "replay": replay,
             "faults": faults, "lifecycle": lifecycle, "routes": routes,
             "routes-stream": routes_stream_part, "routes-none": routes_none,
             "routes-reanchor": routes_reanchor}[part](a, dec, path_csv, work)
            print(f"     {part}: {time.monotonic() - t0:.1f} s", flush=True)
    print(f"{results.count(True)} passed, {results.count(False)} failed")
    return 0 if results and all(results) else 1


if __name__ == "__main__":
    sys.exit(main())
