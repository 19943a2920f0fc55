"""The vehicle of tests/sil/vehicle: a car, its sensors, the routes and the ground-truth geometry.

Nothing here comes from the firmware: the car is a rear-axle kinematic bicycle with its own
steering and powertrain lags, the routes are generated here, and the lateral error is the true
antenna point against the route file's own polyline, computed here (docs/vehicle.md).
"""
import math

WHEELBASE_M = 2.6
ANTENNA_M = 1.585          # GNSS antenna ahead of the rear axle (lmpc-ecu --reference-point-m default)
STEER_TAU_S = 0.08         # first-order road-wheel lag
SPEED_TAU_S = 0.4          # first-order speed lag
ACCEL_MAX_MPS2 = 3.0       # powertrain limit
BRAKE_MAX_MPS2 = 6.0       # brake limit
SUBSTEP_S = 0.005          # integration substep


def wrap(a_rad):
    return math.atan2(math.sin(a_rad), math.cos(a_rad))


class Car:
    """Rear axle at (x, y), heading phi. The steering actuator servoes the SENSOR angle to the
    command with a first-order lag; the road wheels point at sensor angle + steer_offset_rad (an
    alignment error). The speed follows its target with a first-order lag, clipped to the
    acceleration and braking limits."""

    def __init__(self, x_ant_m, y_ant_m, heading_rad, v_mps=0.0, steer_offset_rad=0.0,
                 wheelbase_m=WHEELBASE_M, antenna_m=ANTENNA_M, steer_tau_s=STEER_TAU_S,
                 speed_tau_s=SPEED_TAU_S, accel_max_mps2=ACCEL_MAX_MPS2, brake_max_mps2=BRAKE_MAX_MPS2):
        self.L, self.ref = wheelbase_m, antenna_m
        self.tau_s, self.tau_v = steer_tau_s, speed_tau_s
        self.a_max, self.b_max = accel_max_mps2, brake_max_mps2
        self.phi = heading_rad
        self.x = x_ant_m - antenna_m * math.cos(heading_rad)
        self.y = y_ant_m - antenna_m * math.sin(heading_rad)
        self.v = v_mps
        self.steer_sensor = 0.0            # what the angle sensor reads (rad)
        self.offset = steer_offset_rad
        self.v_target = v_mps              # what the powertrain is asked for
        self.steer_target = 0.0
        self.s_travelled = 0.0

    def wheel_angle(self):
        return self.steer_sensor + self.offset

    def hold_wheels_straight(self):
        """The driver's hands at the start: the road wheels straight, so the sensor reads -offset
        (and the actuator is asked to keep it there)."""
        self.steer_sensor = self.steer_target = -self.offset

    def yaw_rate(self):
        return self.v * math.tan(self.wheel_angle()) / self.L

    def antenna(self):
        return self.x + self.ref * math.cos(self.phi), self.y + self.ref * math.sin(self.phi)

    def accel(self):
        a = (self.v_target - self.v) / self.tau_v
        return min(self.a_max, max(-self.b_max, a))

    def substep(self, dt):
        """One explicit step of at most SUBSTEP_S; exact exponential for the steering lag."""
        self.steer_sensor += (self.steer_target - self.steer_sensor) * (1.0 - math.exp(-dt / self.tau_s))
        a = self.accel()
        v0 = self.v
        v1 = v0 + a * dt
        if self.v_target >= 0.0 > v1:          # the brakes hold at zero, no rolling back
            v1 = 0.0
        v_mid = 0.5 * (v0 + v1)
        w = v_mid * math.tan(self.wheel_angle()) / self.L
        self.x += v_mid * math.cos(self.phi + 0.5 * w * dt) * dt
        self.y += v_mid * math.sin(self.phi + 0.5 * w * dt) * dt
        self.phi = wrap(self.phi + w * dt)
        self.v = v1
        self.s_travelled += abs(v_mid) * dt

    def advance(self, dt, substep_s=SUBSTEP_S):
        n = max(1, int(math.ceil(dt / substep_s - 1e-9)))
        h = dt / n
        for _ in range(n):
            self.substep(h)


# --- routes ------------------------------------------------------------------------------------
def _straight(pts, length_m, spacing_m):
    x, y, h = pts[-1]
    n = max(1, int(round(length_m / spacing_m)))
    for i in range(1, n + 1):
        d = length_m * i / n
        pts.append((x + d * math.cos(h), y + d * math.sin(h), h))


def _arc(pts, radius_m, angle_rad, spacing_m):
    x, y, h = pts[-1]
    cx, cy = x - radius_m * math.sin(h), y + radius_m * math.cos(h)   # left turn
    n = max(1, int(round(radius_m * angle_rad / spacing_m)))
    for i in range(1, n + 1):
        a = h + angle_rad * i / n
        pts.append((cx + radius_m * math.sin(a), cy - radius_m * math.cos(a), a))


def _lane_change(pts, offset_m, length_m, spacing_m):
    """Quintic lateral shift (zero slope and curvature at both ends), along +x only."""
    x, y, h = pts[-1]
    n = max(1, int(round(length_m / spacing_m)))
    for i in range(1, n + 1):
        u = i / n
        pts.append((x + length_m * u, y + offset_m * (10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5), 0.0))


def make_route(shape, lead_in_m=40.0, spacing_m=0.5, arc_deg=240.0, radius_m=60.0, exit_m=120.0,
               lc_offset_m=3.5, lc_length_m=50.0):
    """Points (x, y) of an open route along +x from the origin and the arc length where the
    curve starts and ends. shape: 'arc' (left arc of radius_m over arc_deg) or 'lane' (a left
    lane change of lc_offset_m over lc_length_m)."""
    pts = [(0.0, 0.0, 0.0)]
    _straight(pts, lead_in_m, spacing_m)
    if shape == "arc":
        _arc(pts, radius_m, math.radians(arc_deg), spacing_m)
        curve_len = radius_m * math.radians(arc_deg)
    elif shape == "lane":
        _lane_change(pts, lc_offset_m, lc_length_m, spacing_m)
        curve_len = lc_length_m
    else:
        raise ValueError(f"unknown route shape {shape!r}")
    _straight(pts, exit_m, spacing_m)
    return [(p[0], p[1]) for p in pts], lead_in_m, lead_in_m + curve_len


class Polyline:
    """The route file's own polyline: arc length, signed distance (left positive) of a point to
    the nearest segment, searched in a window around the previous answer (the car moves
    forward); segments only, never extended."""

    def __init__(self, xy):
        self.xy = xy
        self.s = [0.0]
        for (x0, y0), (x1, y1) in zip(xy, xy[1:]):
            self.s.append(self.s[-1] + math.hypot(x1 - x0, y1 - y0))
        self.hint = 0

    def length(self):
        return self.s[-1]

    def _seg(self, i, px, py):
        (x0, y0), (x1, y1) = self.xy[i], self.xy[i + 1]
        dx, dy = x1 - x0, y1 - y0
        ll = dx * dx + dy * dy
        t = 0.0 if ll == 0.0 else min(1.0, max(0.0, ((px - x0) * dx + (py - y0) * dy) / ll))
        qx, qy = x0 + t * dx, y0 + t * dy
        d = math.hypot(px - qx, py - qy)
        cross = dx * (py - y0) - dy * (px - x0)
        return (d if cross >= 0.0 else -d), self.s[i] + t * math.sqrt(ll)

    def project(self, px, py, window=None):
        """(signed distance m, arc length m) of the nearest point; window=None searches all."""
        n = len(self.xy) - 1
        if window is None:
            lo, hi = 0, n
        else:
            lo, hi = max(0, self.hint - window), min(n, self.hint + window)
        best = None
        for i in range(lo, hi):
            e, s = self._seg(i, px, py)
            if best is None or abs(e) < abs(best[0]):
                best, bi = (e, s), i
        self.hint = bi
        return best


def write_route_csv(path, xy, speeds_mps):
    with open(path, "w") as f:
        f.write("x,y,v\n")
        for (x, y), v in zip(xy, speeds_mps):
            f.write(f"{x:.4f},{y:.4f},{v:.4f}\n")
