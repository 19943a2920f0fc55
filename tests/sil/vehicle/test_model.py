#!/usr/bin/python3
"""The vehicle suite's own parts, without a bus: the car against closed-form answers, the ground
truth geometry against known distances, the phase lock, the odometry lies and the gates."""
import math
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import model  # noqa: E402
import suite  # noqa: E402


class CarTest(unittest.TestCase):
    def test_constant_steer_drives_the_bicycle_circle(self):
        car = model.Car(0.0, 0.0, 0.0, v_mps=5.0)
        car.steer_sensor = car.steer_target = 0.1
        r_rear = model.WHEELBASE_M / math.tan(0.1)
        x0, y0 = car.x, car.y
        t_lap = 2 * math.pi * r_rear / 5.0
        car.advance(t_lap)
        self.assertLess(math.hypot(car.x - x0, car.y - y0), 0.01)       # back at the start
        cx, cy = x0, y0 + r_rear                                        # centre to the left
        ax, ay = car.antenna()
        self.assertAlmostEqual(math.hypot(ax - cx, ay - cy), math.hypot(r_rear, model.ANTENNA_M), places=2)
        self.assertAlmostEqual(car.yaw_rate(), 5.0 * math.tan(0.1) / model.WHEELBASE_M, places=9)

    def test_steering_lag_is_80_ms(self):
        car = model.Car(0.0, 0.0, 0.0, v_mps=0.0)
        car.steer_target = 0.2
        car.advance(model.STEER_TAU_S)
        self.assertAlmostEqual(car.steer_sensor, 0.2 * (1 - math.exp(-1)), places=4)

    def test_speed_lag_and_limits(self):
        car = model.Car(0.0, 0.0, 0.0, v_mps=10.0)
        car.v_target = 10.5                                            # small step: the 0.4 s lag
        car.advance(model.SPEED_TAU_S)
        self.assertAlmostEqual(car.v, 10.0 + 0.5 * (1 - math.exp(-1)), delta=0.005)
        car = model.Car(0.0, 0.0, 0.0, v_mps=0.0)
        car.v_target = 20.0                                            # large step: 3 m/s^2
        car.advance(1.0)
        self.assertAlmostEqual(car.v, model.ACCEL_MAX_MPS2, places=6)
        car = model.Car(0.0, 0.0, 0.0, v_mps=10.0)
        car.v_target = 0.0                                             # braking: 6 m/s^2, holds at 0
        car.advance(0.25)
        self.assertAlmostEqual(car.v, 10.0 - 0.25 * model.BRAKE_MAX_MPS2, places=6)
        car.advance(10.0)
        self.assertGreaterEqual(car.v, 0.0)
        self.assertLess(car.v, 1e-6)

    def test_offset_turns_the_wheels_not_the_sensor(self):
        car = model.Car(0.0, 0.0, 0.0, v_mps=8.0, steer_offset_rad=0.02)
        car.advance(1.0)
        self.assertEqual(car.steer_sensor, 0.0)
        self.assertAlmostEqual(car.yaw_rate(), 8.0 * math.tan(0.02) / model.WHEELBASE_M, places=9)
        self.assertGreater(car.phi, 0.05)                              # it drifts left with a straight sensor

    def test_a_driver_holding_the_wheels_straight_drives_straight(self):
        for off in (0.02, -0.02):
            car = model.Car(0.0, 0.0, 0.0, v_mps=8.0, steer_offset_rad=off)
            car.hold_wheels_straight()
            self.assertEqual(car.wheel_angle(), 0.0)
            self.assertEqual(car.steer_sensor, -off)                      # the sensor reads the misalignment
            car.advance(5.0)
            self.assertEqual(car.phi, 0.0)
            self.assertAlmostEqual(car.y, 0.0, places=12)


class GeometryTest(unittest.TestCase):
    def test_arc_route_distances(self):
        xy, s0, s1 = model.make_route("arc", arc_deg=90.0, radius_m=60.0)
        line = model.Polyline(xy)
        self.assertAlmostEqual(line.length(), 40.0 + 60.0 * math.pi / 2 + 120.0, delta=0.01)
        cx, cy = 40.0, 60.0
        a = math.radians(45.0)
        for r, want in ((59.7, 0.3), (60.4, -0.4)):                     # inside the left turn is left
            e, s = line.project(cx + r * math.sin(a), cy - r * math.cos(a))
            self.assertAlmostEqual(e, want, delta=0.002)
            self.assertAlmostEqual(s, 40.0 + 60.0 * a, delta=0.05)

    def test_lane_change_route_and_windowed_search(self):
        xy, s0, s1 = model.make_route("lane")
        self.assertAlmostEqual(xy[-1][1], 3.5, places=6)
        line = model.Polyline(xy)
        line.project(0.0, 0.0)
        e, s = line.project(150.0, 3.5 - 0.25, window=400)
        self.assertAlmostEqual(e, -0.25, places=6)
        e_far, _ = line.project(-5.0, 1.0)                               # not extended before the start
        self.assertAlmostEqual(e_far, math.hypot(5.0, 1.0), places=6)

    def test_route_csv_has_the_speed_column(self):
        case = [c for c in suite.cases(100) if c["name"] == "30-50-arc"][0]
        xy, speeds, line, s0, s1, s_end = suite.route_for(case)
        self.assertAlmostEqual(speeds[0], 30 / 3.6)
        self.assertAlmostEqual(speeds[-1], 50 / 3.6)
        first_fast = next(s for s, v in zip(line.s, speeds) if v > 9)
        self.assertTrue(s0 < first_fast < s1)                           # the change is on the curve
        self.assertLess(s_end, line.length() - 70.0)                    # measured before the end stop


class SuiteTest(unittest.TestCase):
    def test_circular_mean_across_the_wrap(self):
        self.assertAlmostEqual(min(suite.circular_mean([0.099, 0.001], 0.1), 0.1 - suite.circular_mean(
            [0.099, 0.001], 0.1)), 0.0, places=9)
        self.assertAlmostEqual(suite.circular_mean([0.030, 0.032, 0.034], 0.1), 0.032, places=6)

    def test_stream_keeps_the_phase_of_the_control_period(self):
        s = suite.Stream(0.1)
        s.lock(wake_ref=10.0, offset_s=0.03, now=10.5, ctrl_T=0.02)
        self.assertAlmostEqual((s.next - 10.03) / 0.02, round((s.next - 10.03) / 0.02), places=6)
        self.assertGreater(s.next, 10.5)
        t_late = s.next + 0.35
        s.done(t_late)                                                  # 350 ms late: the grid stays
        self.assertGreater(s.next, t_late)
        k = (s.next - 10.03) / 0.02
        self.assertAlmostEqual(k, round(k), places=6)
        self.assertAlmostEqual(s.late[-1], 0.35, places=9)

    def test_lies(self):
        self.assertEqual(suite.lie_odometry("wheel-x2", 5.0, 0.1, 0.01), (10.0, 0.1, 0.01))
        self.assertEqual(suite.lie_odometry("wheel-0", 5.0, 0.1, 0.01), (0.0, 0.1, 0.01))
        self.assertEqual(suite.lie_odometry("yaw-0", 5.0, 0.1, 0.01), (5.0, 0.0, 0.01))
        self.assertEqual(suite.lie_odometry("yaw-0.3", 5.0, 0.1, 0.01), (5.0, 0.3, 0.01))
        self.assertEqual(suite.lie_odometry("steer-0.2", 5.0, 0.1, 0.01), (5.0, 0.1, 0.2))
        with self.assertRaises(ValueError):
            suite.lie_odometry("nonsense", 1, 1, 1)

    def test_first_report_counts_only_new_fault_flags_not_blaming_the_gnss(self):
        def st(t, ff=0, dr=0, verdict=1):
            return (t, {"FaultFlags": ff, "DriftReasons": dr, "Verdict": verdict})
        lie = 8.0
        self.assertIsNone(suite.first_report([st(8.1, dr=0xFF, verdict=2), st(8.2, ff=1 | 4 | 16)], lie))
        self.assertIsNone(suite.first_report([st(7.0, ff=8), st(8.5, ff=8)], lie))    # set before the lie
        self.assertEqual(suite.first_report([st(7.0), st(8.4, ff=2), st(8.5, ff=8)], lie)[0], 8.4)
        self.assertEqual(suite.first_report([st(8.3, ff=1 << 6)], lie)[0], 8.3)          # a widened FaultFlags

    def test_gates(self):
        base = dict(group="speed", max_elat_m=0.1, safe_stop=False, end="s_end")
        self.assertTrue(suite.gate(base)[0])
        self.assertFalse(suite.gate(dict(base, max_elat_m=0.16))[0])
        self.assertFalse(suite.gate(dict(base, safe_stop=True))[0])
        self.assertFalse(suite.gate(dict(base, end="stopped"))[0])
        self.assertFalse(suite.gate(dict(base, group="phase", max_elat_m=0.11))[0])
        self.assertFalse(suite.gate(dict(base, group="offset", max_elat_m=0.06, offset_identified_s=-1.0))[0])
        off = dict(base, group="offset", max_elat_m=0.04, offset_identified_s=-1.0)
        self.assertTrue(suite.gate(off)[0])
        self.assertFalse(suite.gate(dict(off, offset_identified_s=None))[0])     # never (or no ModelStatus)
        self.assertFalse(suite.gate(dict(off, offset_identified_s=10.5))[0])
        self.assertTrue(suite.gate(dict(off, offset_identified_s=9.9))[0])

    def test_offset_identified_from_model_status(self):
        s = [(0.0, 0.0, 0), (1.0, 0.019, 1), (2.0, 0.0205, 1), (3.0, 0.030, 1), (4.0, 0.0199, 1), (5.0, 0.020, 1)]
        self.assertEqual(suite.identified_at(s, 0.02, 0.002), 4.0)                  # left the band at 3 s
        self.assertIsNone(suite.identified_at(s[:4], 0.02, 0.002))
        self.assertIsNone(suite.identified_at([(1.0, 0.02, 0)], 0.02, 0.002))      # not flagged identified
        self.assertEqual(suite.identified_at(s, -0.02, 0.002), None)
        odo = dict(group="odometry", report_s=0.5, max_elat_after_lie_m=0.3)
        self.assertTrue(suite.gate(odo)[0])
        self.assertFalse(suite.gate(dict(odo, report_s=None))[0])
        self.assertFalse(suite.gate(dict(odo, report_s=1.2))[0])
        self.assertFalse(suite.gate(dict(odo, max_elat_after_lie_m=0.5))[0])
        self.assertFalse(suite.gate(dict(group="speed", error="lmpc-ecu sent nothing"))[0])
        never = dict(group="phase", fail="not Active before the curve", ecu_exit=0, bad_frames=0)
        self.assertFalse(suite.gate(never)[0])                          # the ECU's failure: a gate
        self.assertTrue(suite.gate(never, "ci")[0])                     # ... measured in CI
        self.assertFalse(suite.gate(dict(never, group="ref"), "ci")[0])

    def test_ci_gate_checks_the_instrument_and_the_reference(self):
        good = dict(group="speed", max_elat_m=2.5, safe_stop=False, end="s_end", bad_frames=0, ecu_exit=0,
                    send_late_ms=[1.0, 9.0, 16.0])
        self.assertTrue(suite.gate(good, "ci")[0])                      # measured, not judged
        self.assertFalse(suite.gate(dict(good, bad_frames=1), "ci")[0])
        self.assertFalse(suite.gate(dict(good, ecu_exit=6), "ci")[0])
        self.assertFalse(suite.gate(dict(good, send_late_ms=[1.0, 30.0, 40.0]), "ci")[0])
        self.assertFalse(suite.gate(dict(good, group="ref"), "ci")[0])  # the reference keeps 0.10 m
        self.assertTrue(suite.gate(dict(good, group="ref", max_elat_m=0.02), "ci")[0])

    def test_case_list_covers_the_must_show(self):
        names = {c["name"] for c in suite.cases(100)}
        for shape in ("arc", "lane"):
            for n in ("standstill", "30-50", "30-60", "50-30"):
                self.assertIn(f"{n}-{shape}", names)
            for off in ("+0.02", "-0.02"):
                self.assertIn(f"offset{off}-{shape}", names)
        for pm in (100, 20):
            self.assertEqual(sum(1 for n in names if n.startswith(f"phase-{pm}ms-")), 10)
        for lie in ("wheel-x2", "wheel-0", "yaw-0", "yaw-0.3", "steer-0.2"):
            self.assertIn(f"odo-{lie}", names)


class CodecTest(unittest.TestCase):
    def test_fast_codec_equals_the_documented_example(self):
        import random
        import dbc_codec
        dbc = os.path.join(suite.ROOT, "docs", "lmpc.dbc")
        ref, fast = suite.load_codec().Codec(dbc), dbc_codec.FastCodec(dbc)
        rng = random.Random(3)
        spans = {"Odometry": dict(WheelSpeed=(-25.0, 90.0), YawRate=(-3.5, 3.5), SteerAngle=(-1.2, 1.2)),
                 "GNSS_Position": dict(FixQuality=(0, 5), PosX=(-9000.0, 9000.0), PosY=(-100.0, 100.0)),
                 "GNSS_Heading": dict(HeadingQuality=(0, 3), Heading=(-3.2, 3.2), HeadingAccuracy=(0.0, 7.0)),
                 "VehicleRequest": dict(Engage=(0, 1), DriverOverride=(0, 1), SpeedLimit=(0.0, 80.0)),
                 "SteeringCommand": dict(SteerAngleCmd=(-1.0, 1.0)),
                 "ControllerStatus": dict(Verdict=(0, 3), FaultFlags=(0, 63), DriftReasons=(0, 255),
                                          StepTime=(0, 65535))}
        for name, sig in spans.items():
            for _ in range(200):
                phys = {k: rng.uniform(*r) if isinstance(r[0], float) else rng.randint(*r) for k, r in sig.items()}
                ma, mb = ref.encode(name, **phys), fast.encode(name, **phys)
                self.assertEqual(bytes(ma.data), bytes(mb.data), (name, phys))
                self.assertEqual(ma.arbitration_id, mb.arbitration_id)
                na, va = ref.decode(ma.arbitration_id, ma.data)
                nb, vb = fast.decode(mb.arbitration_id, mb.data)
                self.assertEqual(na, nb)
                for k in va:
                    self.assertAlmostEqual(va[k], vb[k], places=9)
        bad = bytearray(mb.data)
        bad[3] ^= 1
        self.assertEqual(fast.decode(mb.arbitration_id, bad), ("ControllerStatus", None))   # CRC: fail closed
        self.assertEqual(fast.decode(mb.arbitration_id, bytes(mb.data[:7])), ("ControllerStatus", None))
        self.assertEqual(fast.decode(0x7FF, bytes(8)), (None, None))


if __name__ == "__main__":
    unittest.main()
