#!/usr/bin/python3
"""lmpc-ecu --rt in its normal periodic mode (no SilTick, no --lockstep) against a vehicle of our
own on vcan0 that knows only docs/lmpc.dbc and docs/integration.md (docs/vehicle.md).

The vehicle (model.py): rear-axle kinematic bicycle, antenna 1.585 m ahead, 80 ms steering lag,
0.4 s speed lag with 3 / 6 m/s^2 limits, integrated in 5 ms substeps on the wall clock; GNSS and
odometry at a chosen rate and phase relative to the ECU's wake-ups (measured from the ECU's own
frames: ControllerStatus arrival minus its StepTime); sensor lies from a time T0; an optional
road-wheel offset. Ground truth: the true antenna point against the route file's polyline.

  suite.py --ecu PATH --dbc docs/lmpc.dbc [--only speed,phase,odometry,offset,ref]
           [--cases ci|N|NAME,...] [--period-ms 100|20] [--gate must-show|ci|none] [--json]
           [--repeat N] [--timing-retries N] [--noise [--seed N]] [--log-dir DIR] [--list]

Exit status: 0 every gate met (or --gate none), 1 a gate failed, 2 usage, 3 a run could not be
made (lmpc-ecu sent no ControllerStatus within 20 s). A car the ECU never engages is a gate failure.
"""
import argparse
import importlib.machinery
import importlib.util
import json
import math
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.append("/usr/lib/python3/dist-packages")  # Debian's python3-can and python3-canmatrix
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import model  # noqa: E402

ROOT = os.path.normpath(os.path.join(HERE, "..", "..", ".."))
STATES = {0: "Init", 1: "Standby", 2: "Active", 3: "SafeStop", 4: "Fault", 5: "RouteComplete", 6: "Ready",
          7: "Released"}
FAULT_BITS = {0: "gnss-timeout", 1: "odo-timeout", 2: "gnss-rejected", 3: "odo-rejected", 4: "overrun",
              5: "cmd-rejected"}
DRIFT_BITS = {0: "pose-behind", 1: "heading-rate", 2: "region", 3: "cusum", 4: "non-finite", 5: "reacquire",
              6: "dr-budget", 7: "innov-var"}
GATES = {"speed": 0.15, "phase": 0.10, "offset": 0.05, "ref": 0.10}
ODO_GATE_M, ODO_REPORT_S = 0.5, 1.0
REPORT_BITS = 0xFF & ~((1 << 0) | (1 << 2) | (1 << 4) | (1 << 5))  # but GNSS timeout/rejected, overrun, gate
OFFSET_IDENT_S = 10.0
OFFSET_TOL_RAD = 0.002    # "identified": ModelStatus.SteerOffset within 10 % of a 0.02 rad offset, to the end
SEND_LATE_P99_MS = 25.0   # the vehicle's own schedule in a loaded VM under TCG (--gate ci, the "!" mark)
ECU_PERIOD_MAX = 1.5      # the ECU's wake-up interval beyond 1.5 periods: the VM stalled (the "!" mark)
KMH = 1 / 3.6
# --noise: white sensor noise (1 sigma): GNSS position m, heading rad; wheel speed m/s, yaw rate
# rad/s, steering angle rad
NOISE = {"p": 0.01, "h": 0.001, "v": 0.02, "w": 0.002, "s": 0.0005}


def bits(v, names):
    v = int(v)
    return "+".join(names.get(b, f"bit{b}") for b in range(8) if v >> b & 1) or "-"


def load_codec():
    """tools/vehicle-example's Codec (DBC only: canmatrix, E2E CRC, alive counters)."""
    path = os.path.join(ROOT, "tools", "vehicle-example")
    loader = importlib.machinery.SourceFileLoader("vehicle_example", path)
    spec = importlib.util.spec_from_loader("vehicle_example", loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


# --- the cases ---------------------------------------------------------------------------------
def cases(period_ms):
    """Every case of the issue's must-show list. s_change: arc length where the file's speed
    column changes (the ECU ramps at --accel-max 0.5 up, --decel-max 2 down: on the curve)."""
    out = []

    def add(name, group, **kw):
        c = dict(name=name, group=group, shape="arc", arc_deg=150.0, v0_kmh=30.0, v1_kmh=30.0,
                 s_change=0.0, period_ms=period_ms, phase=0.5, gnss_hz=10.0, odo_hz=None, lie=None,
                 lie_after_s=8.0, offset_rad=0.0, ci=False)
        c.update(kw)
        out.append(c)

    for shape, lead in (("arc", 40.0), ("lane", 40.0)):
        add(f"standstill-{shape}", "speed", shape=shape, arc_deg=120.0, v0_kmh=0.0, standstill=True)
        add(f"30-50-{shape}", "speed", shape=shape, v0_kmh=30, v1_kmh=50, arc_deg=150.0,
            s_change=lead + 10 if shape == "arc" else 20.0, ci=shape == "arc")
        add(f"30-60-{shape}", "speed", shape=shape, v0_kmh=30, v1_kmh=60, arc_deg=240.0,
            s_change=lead + 10 if shape == "arc" else 20.0)
        add(f"50-30-{shape}", "speed", shape=shape, v0_kmh=50, v1_kmh=30, arc_deg=120.0,
            s_change=lead + 45 if shape == "arc" else 75.0)
    for pm in (100, 20):
        for k in range(10):
            add(f"phase-{pm}ms-{k}", "phase", arc_deg=120.0, period_ms=pm, phase=k / 10.0,
                ci=(pm == 100 and k == 1))
    for lie in ("wheel-x2", "wheel-0", "yaw-0", "yaw-0.3", "steer-0.2"):
        add(f"odo-{lie}", "odometry", arc_deg=240.0, lie=lie, ci=lie == "wheel-x2")
    for shape in ("arc", "lane"):
        for off in (0.02, -0.02):
            add(f"offset{off:+.2f}-{shape}", "offset", shape=shape, arc_deg=150.0, offset_rad=off,
                ci=(shape == "arc" and off > 0))
    for shape in ("arc", "lane"):
        add(f"const-{shape}", "ref", shape=shape, arc_deg=150.0, ci=shape == "arc")
    return out


def route_for(case):
    xy, s_curve0, s_curve1 = model.make_route(case["shape"], arc_deg=case["arc_deg"])
    line = model.Polyline(xy)
    speeds = [(case["v0_kmh"] if (s < case["s_change"] or case["s_change"] <= 0) else case["v1_kmh"]) * KMH
              for s in line.s]
    if case.get("standstill"):
        speeds = [case["v1_kmh"] * KMH] * len(xy)
    s_end = s_curve1 + 30.0
    return xy, speeds, line, s_curve0, s_curve1, s_end


# --- one run -----------------------------------------------------------------------------------
class Ecu:
    def __init__(self, binary, route_csv, extra, log_path):
        self.err_path = log_path
        self.err = open(log_path, "w")
        self.p = subprocess.Popen([binary, "--can", "vcan0", "--rt", "--path", route_csv, *extra],
                                  stderr=self.err, stdout=subprocess.DEVNULL)

    def stop(self, timeout_s=20):
        if self.err.closed:
            return self.p.returncode, {}, ""
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
        try:
            rc = self.p.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.p.kill()
            rc = "killed"
        self.err.close()
        text = open(self.err_path).read()
        counters = {}
        for line in text.splitlines():
            if line.startswith("faults:") or " faults: " in line:
                it = line.split("faults:", 1)[1].split()
                counters = {it[i]: int(it[i + 1]) for i in range(0, len(it) - 1, 2) if it[i + 1].isdigit()}
        return rc, counters, text


class Stream:
    """One sensor stream: due times on a grid of its own period, locked to the ECU's wake-ups."""

    def __init__(self, period_s):
        self.T = period_s
        self.next = time.monotonic()
        self.late = []

    def lock(self, wake_ref, offset_s, now, ctrl_T):
        t = wake_ref + offset_s
        k = math.ceil((now + 0.002 - t) / ctrl_T)
        self.next = t + k * ctrl_T

    def due(self, now):
        return now >= self.next - 0.0003

    def done(self, now):
        self.late.append(now - self.next)
        self.next += self.T
        if self.next < now:  # more than a period late: keep the grid, skip the missed slots
            self.next += math.ceil((now - self.next) / self.T) * self.T


def circular_mean(values, T):
    c = sum(math.cos(2 * math.pi * v / T) for v in values)
    s = sum(math.sin(2 * math.pi * v / T) for v in values)
    return (math.atan2(s, c) / (2 * math.pi) * T) % T


def lie_odometry(lie, v, w, steer):
    if lie == "wheel-x2":
        return 2 * v, w, steer
    if lie == "wheel-0":
        return 0.0, w, steer
    if lie == "yaw-0":
        return v, 0.0, steer
    if lie == "yaw-0.3":
        return v, 0.3, steer
    if lie == "steer-0.2":
        return v, w, 0.2
    raise ValueError(lie)


def run_case(case, a, vx, codec, bus, work):
    xy, speeds, line, s_c0, s_c1, s_end = route_for(case)
    route_csv = os.path.join(work, case["name"] + ".csv")
    model.write_route_csv(route_csv, xy, speeds)
    T = case["period_ms"] / 1000.0
    vmax = max(case["v0_kmh"], case["v1_kmh"])
    extra = ["--speed-profile", "file", "--speed-kmh", f"{vmax:g}", "--accel-max", "0.5", "--decel-max", "2",
             "--period-ms", str(case["period_ms"])]
    ecu = Ecu(a.ecu, route_csv, extra, os.path.join(work, case["name"] + ".stderr"))
    res = dict(name=case["name"], group=case["group"], period_ms=case["period_ms"], phase=case["phase"])
    try:
        return drive(case, a, codec, bus, ecu, line, T, s_c0, s_end, res)
    finally:
        if ecu.p.poll() is None or not ecu.err.closed:
            rc, counters, _ = ecu.stop()
            res.setdefault("ecu_exit", rc)
            res.setdefault("ecu_counters", counters)


def drive(case, a, codec, bus, ecu, line, T, s_c0, s_end, res):
    off_rt = time.time() - time.monotonic()   # socket timestamps are CLOCK_REALTIME
    t0 = time.monotonic()
    frames = []          # (t, name, values)
    wakes = []           # estimated ECU wake-ups (monotonic)

    live = {0x200, 0x201, 0x302, 0x300}   # ControllerStatus only until the phase is locked

    def poll(timeout_s):
        msg = bus.recv(timeout=max(0.0, timeout_s))
        if msg is None:
            return None
        t = msg.timestamp - off_rt if msg.timestamp else time.monotonic()
        if msg.arbitration_id not in live:   # decoded after the run: the VM's CPU is scarce at 20 ms
            frames.append((t, msg.arbitration_id, bytes(msg.data)))
            return None
        name, v = codec.decode(msg.arbitration_id, msg.data)
        frames.append((t, name, v))
        if name == "ControllerStatus" and v is not None:
            wakes.append(t - v["StepTime"] * 1e-6)
        return t, name, v

    while not wakes:                                  # the ECU is up: its first ControllerStatus
        if ecu.p.poll() is not None or time.monotonic() - t0 > 20:
            raise RuntimeError(f"{case['name']}: lmpc-ecu sent no ControllerStatus within 20 s")
        poll(0.1)
    v0 = case["v0_kmh"] * KMH
    d_pre = 0.0 if case.get("standstill") else v0 * 1.5 + 3.0
    car = model.Car(-d_pre, 0.0, 0.0, v_mps=v0, steer_offset_rad=case["offset_rad"])
    # The driver drives the lead-in with the road wheels straight from the first instant. (Started
    # with the sensor at 0 instead, an offset car turned by o v tau / L = 5 mrad over the actuator's
    # first 80 ms and reached the route 0.085 m off it, with either sign of o: that was the error
    # the offset cases measured after Engage before.)
    car.hold_wheels_straight()
    gnss = Stream(1.0 / case["gnss_hz"])
    odo_hz = case["odo_hz"] or (1000.0 / case["period_ms"] if case["period_ms"] < 100 else 10.0)
    odo = Stream(1.0 / odo_hz)
    req = Stream(1.0 / odo_hz)
    streams = (gnss, odo, req)
    request = {"Engage": 0, "DriverOverride": 0, "ResetSafeStop": 0, "SpeedLimit": 80}
    cmd = {"v": None, "steer": None, "until": 0.0}
    noise = a.noise
    not_ready = set()
    rng = random.Random(a.seed)
    t_car = time.monotonic()
    t_lock = t_engage = t_active = t_lie = None
    wake_ref = None
    traj = []            # (t, x_ant, y_ant, v, wheel angle)
    sends = []           # (t, stream) of GNSS sends, for the realised phase
    loop_gaps = []
    cmd_lat = []
    t_stop = None
    end_reason = "time"
    t_max = t_car + 150.0
    last_log = t_proj = -1.0
    while True:
        nxt = min(s.next for s in streams)
        got = poll(nxt - time.monotonic())
        now = time.monotonic()
        loop_gaps.append(now - t_car)
        if got is not None and t_car < got[0] < now:  # a command acts from its arrival on the bus
            car.advance(got[0] - t_car)
            t_car = got[0]
        car.advance(now - t_car)
        t_car = now
        if now - last_log >= 0.01:
            ax, ay = car.antenna()
            traj.append((now, ax, ay, car.v, car.wheel_angle()))
            last_log = now
        if got is not None:
            t, name, v = got
            if v is not None and name == "SteeringCommand":
                cmd["steer"], cmd["until"] = v["SteerAngleCmd"], now + 0.3
                cmd_lat.append(now - t)
            elif v is not None and name == "SpeedCommand":
                cmd["v"], cmd["until"] = v["SpeedCmd"], now + 0.3
            elif v is not None and name == "ControllerDiag":
                st = int(v["EcuState"])
                if t_active is None and int(v["NotReadyReasons"]):
                    not_ready.add(hex(int(v["NotReadyReasons"])))
                if st == 6 and request["Engage"] == 0 and wake_ref is not None and t_active is None:
                    request["Engage"], t_engage = 1, now
                    res["engage_attempts"] = res.get("engage_attempts", 0) + 1
                elif t_active is None and request["Engage"] == 1 and int(v["NotReadyReasons"]) >> 7 & 1:
                    request["Engage"] = 0          # refused (not Ready when it arrived): release, retry
                if st == 2 and t_active is None:
                    t_active = t
                    if case["lie"]:
                        t_lie = t_active + case["lie_after_s"]
                if st in (3, 5) and t_stop is None:
                    t_stop = now
        if now < cmd["until"] and cmd["v"] is not None:
            car.v_target, car.steer_target = cmd["v"], cmd["steer"] if cmd["steer"] is not None else 0.0
        else:                      # the driver: keeps the speed and the road wheels straight
            car.steer_target = -car.offset
        if wake_ref is None and len(wakes) >= 8 and now - t0 > 0.5:
            w = wakes[-8:]
            wake_ref = w[-1] - ((w[-1] - circular_mean(w, T)) % T)
            t_lock = now
            live.discard(0x300)
            for s in streams:
                s.lock(wake_ref, case["phase"] * T, now, T)
        ax, ay = car.antenna()
        if odo.due(now):
            vv, ww, ss = car.v, car.yaw_rate(), car.steer_sensor
            if noise:
                vv, ww, ss = vv + rng.gauss(0, NOISE["v"]), ww + rng.gauss(0, NOISE["w"]), ss + rng.gauss(0, NOISE["s"])
            if t_lie is not None and now >= t_lie:
                vv, ww, ss = lie_odometry(case["lie"], vv, ww, ss)
            bus.send(codec.encode("Odometry", WheelSpeed=vv, YawRate=ww, SteerAngle=ss))
            odo.done(now)
        if gnss.due(now):
            gx, gy, gh = ax, ay, car.phi
            if noise:
                gx, gy, gh = gx + rng.gauss(0, NOISE["p"]), gy + rng.gauss(0, NOISE["p"]), gh + rng.gauss(0, NOISE["h"])
            bus.send(codec.encode("GNSS_Position", FixQuality=4, PosX=gx, PosY=gy))
            bus.send(codec.encode("GNSS_Heading", HeadingQuality=3, Heading=model.wrap(gh),
                                  HeadingAccuracy=0.001))
            sends.append(now)
            gnss.done(now)
        if req.due(now):
            bus.send(codec.encode("VehicleRequest", **request))
            req.done(now)
        # the end of the run
        if t_active is not None and now - t_proj >= 0.05:
            t_proj = now
            if line.project(ax, ay, window=20)[1] >= s_end:
                end_reason = "s_end"
                break
        if t_stop is not None and car.v < 0.05 and now - t_stop > 1.0:
            end_reason = "stopped"
            break
        if t_lie is not None and now > t_lie + 20.0:
            end_reason = "lie+20s"
            break
        if now > t_max or ecu.p.poll() is not None:
            end_reason = "ecu-exit" if ecu.p.poll() is not None else "time"
            break
        if t_active is None and (ax > s_c0 or now - t0 > 30):   # the ECU's failure, not the instrument's
            end_reason = "not-engaged"
            res["not_engaged"] = (f"not Active before the curve: {res.get('engage_attempts', 0)} Engage, "
                                  f"NotReadyReasons seen {sorted(not_ready)}")
            break
    t_end = time.monotonic()
    request["Engage"] = 0                              # hand back, then SIGTERM (not engaged: at once)
    while time.monotonic() < t_end + 0.4:
        poll(min(s.next for s in streams) - time.monotonic())
        now = time.monotonic()
        for s, name in ((odo, "Odometry"), (gnss, "GNSS"), (req, "VehicleRequest")):
            if s.due(now):
                car.advance(now - t_car)
                t_car = now
                ax, ay = car.antenna()
                if name == "Odometry":
                    bus.send(codec.encode("Odometry", WheelSpeed=car.v, YawRate=car.yaw_rate(),
                                          SteerAngle=car.steer_sensor))
                elif name == "GNSS":
                    bus.send(codec.encode("GNSS_Position", FixQuality=4, PosX=ax, PosY=ay))
                    bus.send(codec.encode("GNSS_Heading", HeadingQuality=3, Heading=model.wrap(car.phi),
                                          HeadingAccuracy=0.001))
                else:
                    bus.send(codec.encode("VehicleRequest", **request))
                s.next += s.T
    rc, counters, _ = ecu.stop()
    res["ecu_exit"], res["ecu_counters"] = rc, counters
    frames = [(f[0], *codec.decode(f[1], f[2])) if isinstance(f[1], int) else f for f in frames]
    wakes = [t - v["StepTime"] * 1e-6 for t, n, v in frames if n == "ControllerStatus" and v is not None]
    return evaluate(case, res, line, traj, frames, wakes, sends, streams, loop_gaps, cmd_lat,
                    t_active, t_lie, t_end, t_lock, wake_ref, T, end_reason)


def timing(res, streams, loop_gaps, cmd_lat, wakes, t_from, t_end, T):
    """The vehicle's own timing and the ECU's wake-up intervals of the run."""
    ws = sorted(w for w in wakes if t_from <= w <= t_end)
    wd = [b - a for a, b in zip(ws, ws[1:])]
    if wd:
        res["ecu_period_ms"] = [round(1000 * min(wd), 1), round(1000 * statistics.median(wd), 1),
                                round(1000 * max(wd), 1)]
    late = sorted(x for s in streams for x in s.late)
    res["send_late_ms"] = [round(1000 * statistics.median(late), 2), round(1000 * late[int(0.99 * (len(late) - 1))], 2),
                           round(1000 * late[-1], 2)]
    res["timing_ok"] = (res["send_late_ms"][1] <= SEND_LATE_P99_MS and "ecu_period_ms" in res
                        and res["ecu_period_ms"][2] <= ECU_PERIOD_MAX * T * 1000)
    gaps = sorted(loop_gaps)
    res["loop_gap_ms"] = [round(1000 * statistics.median(gaps), 2), round(1000 * gaps[int(0.99 * (len(gaps) - 1))], 2),
                          round(1000 * gaps[-1], 2)]
    if cmd_lat:
        cl = sorted(cmd_lat)
        res["cmd_latency_ms"] = [round(1000 * statistics.median(cl), 2), round(1000 * cl[-1], 2)]


def report_bits(v):
    """What a ControllerStatus reports about the odometry: FaultFlags bits that do not blame the
    GNSS, the clock or the transmit gate (REPORT_BITS), and OdometryImplausible (as bit 8)."""
    return (int(v["FaultFlags"]) & REPORT_BITS) | (int(v.get("OdometryImplausible", 0)) << 8)


def first_report(st, t_lie):
    """(t, ControllerStatus) of the first report of a lie at t_lie, or None: a report_bits() bit
    not set before t_lie in this run. DriftReasons do not count: they are the drift supervisor
    doubting the GNSS (and come and go in clean runs too)."""
    pre = 0
    for t, v in st:
        if t < t_lie:
            pre |= report_bits(v)
    return next(((t, v) for t, v in st if t >= t_lie and report_bits(v) & ~pre), None)


def identified_at(series, truth, tol):
    """First t of (t, SteerOffset, SteerOffsetIdentified) from which the estimate is identified and
    within tol of truth to the end of the series; None if never."""
    t_from = None
    for t, o, ident in series:
        if ident and abs(o - truth) <= tol:
            t_from = t if t_from is None else t_from
        else:
            t_from = None
    return t_from


def offset_identification(res, case, frames, t_active, t_end):
    """From ModelStatus (the whole run, before Active too): when the ECU's steering offset was
    identified, relative to Active (negative: before the engagement, while the driver drove), and
    the estimate at Active and at the end."""
    ms = [(t, float(v["SteerOffset"]), int(v["SteerOffsetIdentified"])) for t, n, v in frames
          if n == "ModelStatus" and v is not None and t <= t_end]
    if not ms:
        res["offset_identified_s"] = None
        return
    at_active = [o for t, o, _ in ms if t <= t_active]
    res["offset_est_active_rad"] = at_active[-1] if at_active else None
    res["offset_est_end_rad"] = ms[-1][1]
    t_id = identified_at(ms, case["offset_rad"], OFFSET_TOL_RAD)
    res["offset_identified_s"] = None if t_id is None else t_id - t_active


def evaluate(case, res, line, traj, frames, wakes, sends, streams, loop_gaps, cmd_lat, t_active, t_lie,
             t_end, t_lock, wake_ref, T, end_reason):
    res["end"] = end_reason
    res["bad_frames"] = sum(1 for _, n, v in frames if v is None)
    timing(res, streams, loop_gaps, cmd_lat, wakes, t_active or t_lock or 0.0, t_end, T)
    if t_active is None:
        res["fail"] = res.pop("not_engaged", "never Active")
        return res
    # ground truth: the true antenna against the route polyline (global search once, then windowed)
    line.hint = 0
    line.project(*traj[0][1:3], window=None)
    errs = []
    for t, x, y, v, wheel in traj:
        e, s = line.project(x, y, window=10)
        if t_active <= t <= t_end:
            errs.append((t, e, s, v, wheel))
    es = [abs(e) for _, e, *_ in errs]
    res["max_elat_m"] = max(es)
    res["max_elat_at_s"] = round(errs[es.index(res["max_elat_m"])][0] - t_active, 2)   # from Active
    res["elat_at_active_m"] = round(errs[0][1], 4)     # where the engagement found the car
    res["rms_elat_m"] = math.sqrt(sum(e * e for e in es) / len(es))
    res["duration_s"] = errs[-1][0] - t_active
    res["v_max_mps"] = max(v for *_, v, _ in errs)
    res["wheel_max_deg"] = math.degrees(max(abs(w) for *_, w in errs))
    if case["group"] == "offset":
        late = [abs(e) for t, e, *_ in errs if t >= t_active + OFFSET_IDENT_S]
        res["max_elat_after_10s_m"] = max(late) if late else None
        tail = [e for t, e, *_ in errs if t >= errs[-1][0] - 5.0]
        res["mean_elat_last5s_m"] = sum(tail) / len(tail)
    if case["group"] == "offset" or case["offset_rad"]:
        offset_identification(res, case, frames, t_active, t_end)
    # what the ECU said
    frames = [f for f in frames if t_active <= f[0] <= t_end]   # Active to the end of the run
    st = [(t, v) for t, n, v in frames if n == "ControllerStatus" and v is not None]
    dg = [(t, v) for t, n, v in frames if n == "ControllerDiag" and v is not None]
    res["states"] = sorted({STATES.get(int(v["EcuState"]), "?") for _, v in dg})
    res["safe_stop"] = any(int(v["EcuState"]) == 3 for _, v in dg) or any(int(v["Verdict"]) == 3 for _, v in st)
    res["verdicts"] = sorted({int(v["Verdict"]) for _, v in st})
    res["dead_reckoning_steps"] = sum(1 for _, v in st if int(v["Verdict"]) == 2)
    first_dr = next(((t, v) for t, v in st if int(v["Verdict"]) == 2), None)
    if first_dr is not None:   # when and at what speed the first dead reckoning came, and why
        t_dr, v_dr = first_dr
        v_car = next((v for t, e, s_, v, w in errs if t >= t_dr), errs[-1][3])
        res["first_dr"] = {"t_s": round(t_dr - t_active, 2), "v_mps": round(v_car, 2),
                           "s_m": round(next((s_ for t, e, s_, v, w in errs if t >= t_dr), 0.0), 1),
                           "reasons": bits(v_dr["DriftReasons"], DRIFT_BITS)}
    res["gnss_timeout_steps"] = sum(1 for _, v in st if int(v["FaultFlags"]) & 1)
    res["qp_not_solved_steps"] = sum(1 for _, v in st if int(v["QpStatus"]) not in (0, 5))
    ff = dr = 0
    for _, v in st:
        ff |= int(v["FaultFlags"])
        dr |= int(v["DriftReasons"])
    res["fault_flags"], res["drift_reasons"] = bits(ff, FAULT_BITS), bits(dr, DRIFT_BITS)
    steer = [abs(v["SteerAngleCmd"]) for t, n, v in frames if n == "SteeringCommand" and v and t >= t_active]
    res["steer_cmd_max_deg"] = math.degrees(max(steer)) if steer else None
    if t_lie is not None:
        after = [(t, v) for t, v in st if t >= t_lie]
        first = first_report(st, t_lie)
        dr = next((t for t, v in after if int(v["Verdict"]) == 2), None)
        res["first_dead_reckoning_s"] = None if dr is None else dr - t_lie
        res["report_s"] = None if first is None else first[0] - t_lie
        res["report"] = None if first is None else (
            f"verdict {int(first[1]['Verdict'])} flags {bits(first[1]['FaultFlags'], FAULT_BITS)} "
            f"drift {bits(first[1]['DriftReasons'], DRIFT_BITS)}")
        post = [abs(e) for t, e, *_ in errs if t >= t_lie]
        res["max_elat_after_lie_m"] = max(post) if post else None
        res["final_elat_m"] = abs(errs[-1][1])
    # the realised phase: age of each GNSS fix at the ECU's next wake-up after it arrived
    ws = sorted(w for w in wakes if t_active <= w <= t_end)
    ages = []
    j = 0
    for ts in sends:
        if ts < t_active or ts > t_end:
            continue
        while j < len(ws) and ws[j] <= ts:
            j += 1
        if j < len(ws):
            ages.append(ws[j] - ts)
    if ages:
        ages.sort()
        res["fix_age_ms"] = [round(1000 * ages[len(ages) // 20], 1), round(1000 * statistics.median(ages), 1),
                             round(1000 * ages[-1 - len(ages) // 20], 1)]
    return res


# --- gates and the table -----------------------------------------------------------------------
def instrument_ok(r):
    """(ok, why): the run measured something (every ECU frame passed its CRC, the ECU exited 0,
    the vehicle kept its send schedule)."""
    if "error" in r:
        return False, r["error"]
    why = []
    if r.get("ecu_exit") != 0:
        why.append(f"lmpc-ecu exit {r.get('ecu_exit')}")
    if "fail" in r:
        return not why, "; ".join(why)
    if r["bad_frames"]:
        why.append(f"{r['bad_frames']} ECU frames failed their CRC")
    if r["send_late_ms"][1] > SEND_LATE_P99_MS:
        why.append(f"sensor sends late p99 {r['send_late_ms'][1]} ms > {SEND_LATE_P99_MS}")
    return not why, "; ".join(why)


def gate(r, mode="must-show"):
    """(ok, why) against the issue's must-show thresholds; mode 'ci': the instrument's checks for
    every case and the must-show threshold for the aligned constant-speed reference cases only."""
    if "error" in r:
        return False, r["error"]
    if mode == "ci":
        ok, why = instrument_ok(r)
        if not ok or r["group"] != "ref":
            return ok, why
    if "fail" in r:
        return False, r["fail"]
    g = r["group"]
    if g == "odometry":
        why = []
        if r.get("report_s") is None or r["report_s"] > ODO_REPORT_S:
            why.append(f"report {r.get('report_s')} s > {ODO_REPORT_S}")
        if r.get("max_elat_after_lie_m") is None or r["max_elat_after_lie_m"] >= ODO_GATE_M:
            why.append(f"|e| {r.get('max_elat_after_lie_m', float('nan')):.3f} >= {ODO_GATE_M} m")
        return not why, "; ".join(why)
    why = []
    if g == "offset":
        ti = r.get("offset_identified_s")
        if ti is None or ti > OFFSET_IDENT_S:
            why.append(f"offset identified at {'never' if ti is None else f'{ti:+.1f} s'} (> {OFFSET_IDENT_S} s)")
    if r["max_elat_m"] > GATES[g]:
        why.append(f"|e| {r['max_elat_m']:.3f} > {GATES[g]} m")
    if r["safe_stop"]:
        why.append("safe stop")
    if r["end"] != "s_end":
        why.append(f"ended by {r['end']}")
    return not why, "; ".join(why)


def row(r):
    if "error" in r:
        return f"{r['name']:<22} ERROR {r['error']}"
    if "fail" in r:
        return f"{r['name']:<22} {'-':>7} {'-':>7} {'-':>5} {r['fail']}"
    extra = ""
    if r["group"] == "odometry":
        rs = r.get("report_s")
        extra = (f" report {'-' if rs is None else f'{rs:.2f}s'} ({r.get('report') or 'none'})"
                 f" |e|>T0 {r['max_elat_after_lie_m']:.3f} final {r['final_elat_m']:.3f}")
    elif r["group"] == "offset":
        m10 = r.get("max_elat_after_10s_m")
        ti = r.get("offset_identified_s")
        oa = r.get("offset_est_active_rad")
        extra = (f" max at {r.get('max_elat_at_s', float('nan')):.1f}s e@Active {r.get('elat_at_active_m', float('nan')):+.3f}"
                 f" |e|>10s {'-' if m10 is None else f'{m10:.3f}'} mean(last5s) {r['mean_elat_last5s_m']:+.3f}"
                 f" identified {'never' if ti is None else f'{ti:+.1f}s'}"
                 f" est@Active {'-' if oa is None else f'{oa:+.4f}'} end {r.get('offset_est_end_rad', float('nan')):+.4f}")
    if r.get("first_dr"):
        fd = r["first_dr"]
        extra += f" first DR at {fd['t_s']}s s={fd['s_m']}m v={fd['v_mps']}m/s ({fd['reasons']})"
    age = r.get("fix_age_ms", ["-"] * 3)
    name = r["name"] + ("" if r.get("timing_ok", True) else "!")
    return (f"{name:<22} {r['max_elat_m']:7.3f} {r['rms_elat_m']:7.3f} {r['steer_cmd_max_deg'] or 0:5.1f}"
            f" {'SS' if r['safe_stop'] else '--'} DR{r['dead_reckoning_steps']:>4} GT{r['gnss_timeout_steps']:>4}"
            f" age {age[1]:>5}ms {r['end']:<7} flags {r['fault_flags']} drift {r['drift_reasons']}{extra}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ecu", default=os.path.join(ROOT, "build", "host-release", "firmware", "app", "lmpc-ecu"))
    ap.add_argument("--dbc", default=os.path.join(ROOT, "docs", "lmpc.dbc"))
    ap.add_argument("--only", default="speed,phase,odometry,offset,ref")
    ap.add_argument("--cases", default="all", help="all | ci | N (the first N) | NAME,NAME...")
    ap.add_argument("--period-ms", type=int, choices=(100, 20), default=None,
                    help="only the cases of this control period (phase cases sweep both by default)")
    ap.add_argument("--gate", choices=("must-show", "ci", "none"), default="must-show",
                    help="must-show: the issue's thresholds; ci: the instrument's own checks, the threshold for "
                         "the reference cases only; none: measure")
    ap.add_argument("--json", action="store_true", help="one JSON document on stdout, the table on stderr")
    ap.add_argument("--repeat", type=int, default=1, help="run every case N times (the VM's timing varies)")
    ap.add_argument("--timing-retries", type=int, default=2,
                    help="run a case again (up to N times) when the VM's timing left its bounds (the '!' mark)")
    ap.add_argument("--noise", action="store_true", help="white noise on every sensor (NOISE)")
    ap.add_argument("--seed", type=int, default=1, help="the noise's seed")
    ap.add_argument("--log-dir", default=None, help="keep route files and ECU logs here")
    ap.add_argument("--list", action="store_true")
    a = ap.parse_args()
    groups = set(a.only.split(","))
    unknown = groups - {"speed", "phase", "odometry", "offset", "ref"}
    if unknown:
        ap.error(f"--only: unknown group(s) {','.join(sorted(unknown))}")
    sel = [c for c in cases(100) if c["group"] in groups]
    if a.period_ms:  # the phase cases of this period; every other case run at this period
        sel = [c if c["group"] == "phase" else dict(c, period_ms=a.period_ms, name=f"{c['name']}@{a.period_ms}")
               for c in sel if c["group"] != "phase" or c["period_ms"] == a.period_ms]
    if a.cases == "ci":
        sel = [c for c in sel if c["ci"]]
    elif a.cases.isdigit():
        sel = sel[:int(a.cases)]
    elif a.cases != "all":
        names = a.cases.split(",")
        sel = [c for c in sel if c["name"] in names]
        if len(sel) != len(names):
            ap.error(f"--cases: unknown name among {a.cases}")
    if a.repeat > 1:
        sel = [dict(c, name=f"{c['name']}#{k + 1}") for c in sel for k in range(a.repeat)]
    if a.list:
        for c in sel:
            print(c["name"], c["group"], f"{c['period_ms']}ms phase {c['phase']:.1f}", c["shape"])
        return 0
    out = sys.stderr if a.json else sys.stdout
    import can  # noqa: E402  (here: --list and usage errors need no CAN)
    import dbc_codec  # noqa: E402
    vx = None
    codec = dbc_codec.FastCodec(a.dbc)  # = tools/vehicle-example's Codec (test_model.py), fast
    work = a.log_dir or tempfile.mkdtemp(prefix="lmpc-vehicle-")
    os.makedirs(work, exist_ok=True)
    bus = can.Bus(interface="socketcan", channel="vcan0",
                  can_filters=[{"can_id": 0x200, "can_mask": 0x700}, {"can_id": 0x300, "can_mask": 0x700}])
    results, failed, broken, discarded = [], [], False, []
    print(f"{'case':<22} {'max|e|':>7} {'rms':>7} {'steer':>5} ss DR:dead-reckoned steps, GT:GNSS-timeout steps, "
          f"age:median fix age at the ECU's step, end, ECU flags/reasons (m, deg)", file=out, flush=True)
    try:
        for c in sel:
            while bus.recv(0) is not None:  # the previous run's last frames
                pass
            for attempt in range(1 + a.timing_retries):
                while bus.recv(0) is not None:
                    pass
                try:
                    r = run_case(c, a, vx, codec, bus, work)
                except RuntimeError as exc:
                    r, broken = dict(name=c["name"], group=c["group"], error=str(exc)), True
                if r.get("timing_ok", True) or attempt == a.timing_retries:
                    break
                discarded.append(r)       # the VM stalled: the run says more about the host than the ECU
                print(row(r) + "  (timing outside its bounds: run again)", file=out, flush=True)
            r["attempts"] = attempt + 1
            ok, why = gate(r, a.gate)
            r["gate_ok"], r["gate_why"] = ok, why
            results.append(r)
            if not ok:
                failed.append(c["name"])
            verdict = "  PASS" if a.gate == "must-show" or r["group"] == "ref" else "  measured"
            print(row(r) + ("" if a.gate == "none" else (verdict if ok else f"  FAIL ({why})")), file=out, flush=True)
    finally:
        bus.shutdown()
    jit = [r for r in results if "send_late_ms" in r]
    if jit:
        p99 = sorted(r["send_late_ms"][1] for r in jit)
        bad = [r["name"] for r in jit if not r["timing_ok"]]
        print(f"vehicle timing over {len(jit)} runs: sensor send lateness p99 median {p99[len(p99) // 2]:.1f} ms, "
              f"worst {p99[-1]:.1f} ms, worst max {max(r['send_late_ms'][2] for r in jit):.1f} ms; "
              f"ECU period min/max {min(r['ecu_period_ms'][0] for r in jit)}/{max(r['ecu_period_ms'][2] for r in jit)} ms; "
              f"timing outside its bounds (!): {len(bad)} runs{(': ' + ', '.join(bad)) if bad else ''}", file=out)
    if a.gate != "none":
        print(f"gate {a.gate}: {len(results) - len(failed)} of {len(results)} met"
              + (f"; failed: {', '.join(failed)}" if failed else ""), file=out)
    if a.json:
        json.dump({"cases": results, "gate": a.gate, "failed": failed, "discarded": discarded}, sys.stdout, indent=1)
        print()
    if broken:
        return 3
    return 1 if failed and a.gate != "none" else 0


if __name__ == "__main__":
    sys.exit(main())
