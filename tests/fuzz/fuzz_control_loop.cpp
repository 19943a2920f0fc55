// The whole receive path of the firmware loop: ControlLoop<PaperDims> fed with arbitrary frame
// sequences (raw frames, and well-formed frames with fuzzed values and counters, so that the
// loop gets active), arbitrary step times, resets, external safe-stop requests and bus states
// (bus-off events, counter jumps and wrap-around).
// Properties, every step: every frame sent decodes; commands only when the loop is active;
// every command finite, inside the absolute limits and, between consecutive commanded steps,
// inside the rate limits (the safe-stop ramp included); a latched safe stop stays latched (until
// reset() or an accepted ResetSafeStop). Route transfers (well-formed with fuzzed points, counts
// and corruptions, and raw route frames) go to a RouteReceiver; between steps an accepted route is
// adopted: the loop's path is then the receiver's, its RouteId the accepted one, and a refused
// transfer never changes the path in force; RouteStatus always decodes.
#include <cstddef>
#include <cstdint>
#include <iterator>
#include <memory>

#include "app/control_loop.hpp"
#include "app/route_io.hpp"
#include "fuzz_input.hpp"
#include "fuzz_path.hpp"
#include "hal/manual_clock.hpp"
#include "protocol/messages.hpp"

namespace lmpc::fuzz {
namespace {

using namespace lmpc::app;
using Loop = ControlLoop<PaperDims, FuzzPath>;
using Routes = RouteReceiver<FuzzPath, 64>;
constexpr std::uint64_t kT_us = PaperDims::kPeriodUs;
constexpr double kT_s = static_cast<double>(PaperDims::kPeriod_s);
constexpr double kTol = 1e-9;

// Engaged paths reachable without a VehicleRequest; fuzzed requests still arrive (override,
// reset, speed limit, their timeout).
LoopConfig fuzzConfig() {
  LoopConfig c;
  c.auto_engage = true;
  return c;
}

struct Harness {
  hal::ManualClock clock{0};
  LoopConfig cfg = fuzzConfig();
  Loop loop{cfg, fuzzPath(), clock};
  Routes routes{loop.faultCounters(), RouteOptions{}, 0};
  std::uint8_t route_counter[4] = {};
  std::uint64_t now_us = 0;
  std::uint8_t counter[4] = {};
  std::uint32_t prev_resets = 0;
  bool prev_sent = false;
  Input prev = Input::Zero();
  bool prev_latched = false;
  hal::CanCounters bus;

  void busState(FuzzInput& in) {
    const std::uint8_t sel = in.u8();
    bus.bus_off += sel < 200 ? sel % 3 : in.u32();  // usually 0..2 new events; any jump, wrapping
    bus.in_bus_off = (in.u8() & 1) != 0;
    const bool was_active = loop.active();
    const std::uint32_t before = loop.counters().bus_off;
    const bool new_event = bus.bus_off != last_bus_off;
    last_bus_off = bus.bus_off;
    loop.onBusState(bus);
    FUZZ_CHECK(loop.inBusOff() == bus.in_bus_off);
    if (new_event) FUZZ_CHECK(loop.counters().bus_off > before || before == UINT32_MAX);
    if (new_event && was_active) FUZZ_CHECK(loop.safeStopLatched());
  }
  std::uint32_t last_bus_off = 0;

  std::uint8_t nextCounter(FuzzInput& in, int i) {
    const std::uint8_t sel = in.u8();
    if (sel < 200) return counter[i] = protocol::nextCounter(counter[i]);
    return sel % 16;  // repeat, jump, or 15 (never valid)
  }
  std::uint64_t stamp(FuzzInput& in) {
    const std::uint8_t sel = in.u8();
    if (sel < 240) return now_us + sel * 100u;
    return in.u64();
  }
  void feed(const protocol::EncodeResult& e, std::uint64_t stamp_us) {
    if (e.status != protocol::Status::Ok) return;
    hal::CanFrame f = e.frame;
    f.stamp_us = stamp_us;
    loop.onFrame(f);
  }
  void gnss(FuzzInput& in) {
    protocol::GnssPosition p;
    const double x = in.u16() * 0.01;  // 0..655 m along the path
    p.x_m = x;
    p.y_m = fuzzPathY(x) + static_cast<std::int8_t>(in.u8()) * 0.05;
    if (in.u8() < 8) p.x_m = in.scaled(0.5), p.y_m = in.scaled(0.5);
    const std::uint8_t fix = in.u8();
    p.fix = static_cast<protocol::FixQuality>(fix < 200 ? 4 : fix % 6);
    feed(protocol::encode(p, nextCounter(in, 0)), stamp(in));
    protocol::GnssHeading h;
    h.heading_rad = static_cast<std::int16_t>(in.u16()) * 1e-4;
    h.heading_accuracy_rad = in.u8() * 1e-3;
    const std::uint8_t q = in.u8();
    h.quality = static_cast<protocol::HeadingQuality>(q < 200 ? 3 : q % 4);
    feed(protocol::encode(h, nextCounter(in, 1)), stamp(in));
  }
  void odometry(FuzzInput& in) {
    protocol::Odometry o;
    o.wheel_speed_mps = in.u8() < 240 ? in.u16() * 5e-4 : in.scaled(0.01);
    o.yaw_rate_rps = static_cast<std::int16_t>(in.u16()) * 2e-5;
    o.steer_rad = static_cast<std::int16_t>(in.u16()) * 1.5e-5;
    feed(protocol::encode(o, nextCounter(in, 2)), stamp(in));
  }
  void request(FuzzInput& in) {
    const std::uint8_t bits = in.u8();
    protocol::VehicleRequest r{(bits & 1) != 0, (bits & 6) == 6, (bits & 8) != 0, in.u16() * 0.01};
    if (r.speed_limit_mps > 80) r.speed_limit_mps = 80;
    feed(protocol::encode(r, nextCounter(in, 3)), stamp(in));
  }
  void rawFrame(FuzzInput& in) {
    hal::CanFrame f;
    const std::uint8_t sel = in.u8();
    f.id = sel < 160 ? protocol::kGnssPosition.id + sel % 4 : (sel < 192 ? protocol::kRouteHeader.id + sel % 4 : in.u32());
    const std::uint8_t len = in.u8();
    f.len = len < 192 ? 8 : len;
    in.bytes(f.data, 8);
    const protocol::FrameSpec* spec = protocol::findFrame(f.id);
    if (spec != nullptr && f.len == spec->dlc && (in.u8() & 1)) f.data[0] = protocol::e2eCrc(spec->data_id, f.data, 8);
    f.stamp_us = stamp(in);
    if (!routes.onFrame(f, now_us)) loop.onFrame(f);
  }
  // A route transfer near the path (or anywhere), 0..70 points, sometimes cut, reordered or with a
  // wrong checksum; encoded as tools/send-route does.
  void routeFrame(const protocol::FrameSpec& spec, protocol::SignalValues& v, FuzzInput& in) {
    hal::CanFrame f;
    std::uint8_t& c = route_counter[spec.id & 3u];
    if (protocol::encodeFrame(spec, v, c, f) != protocol::Status::Ok) return;
    c = protocol::nextCounter(c);
    if (in.u8() < 4) f.data[1 + in.u8() % 7] ^= static_cast<std::uint8_t>(1u << (in.u8() % 8));  // CRC fails
    routes.onFrame(f, now_us);
  }
  void route(FuzzInput& in) {
    using protocol::signalIndex;
    const int n = in.u8() % 71;
    const std::uint8_t flags = in.u8();
    protocol::SignalValues h;
    h.v[signalIndex(protocol::kRouteHeader, "RouteId")] = in.u8();
    h.v[signalIndex(protocol::kRouteHeader, "Closed")] = (flags & 1) != 0;
    h.v[signalIndex(protocol::kRouteHeader, "MoreFollows")] = (flags & 2) != 0;
    h.v[signalIndex(protocol::kRouteHeader, "Continuation")] = (flags & 4) != 0;
    h.v[signalIndex(protocol::kRouteHeader, "SegmentCount")] = n > 0 ? n : 1;
    h.v[signalIndex(protocol::kRouteHeader, "WindowStart")] = in.u16() * 0.1;
    routeFrame(protocol::kRouteHeader, h, in);
    protocol::SignalValues st;
    const double x0 = in.u16() * 0.01;
    st.v[signalIndex(protocol::kRouteStart, "StartX")] = std::round(x0 * 1000) / 1000;
    st.v[signalIndex(protocol::kRouteStart, "StartY")] = std::round(fuzzPathY(x0) * 1000) / 1000;
    routeFrame(protocol::kRouteStart, st, in);
    double x = x0, y = fuzzPathY(x0);
    for (int i = 0; i < n; ++i) {
      protocol::SignalValues sg;
      const double step = in.u8() * 0.05;  // 0..12.75 m along x
      const double nx = x + step, ny = in.u8() < 16 ? y + static_cast<std::int8_t>(in.u8()) * 0.1 : fuzzPathY(nx);
      const double dx = std::round((nx - x) * 1000) / 1000, dy = std::round((ny - y) * 1000) / 1000;
      x += dx;
      y += dy;
      sg.v[signalIndex(protocol::kRouteSegment, "SegmentIndex")] = (in.u8() < 4) ? in.u8() % 72 : i;
      sg.v[signalIndex(protocol::kRouteSegment, "DeltaX")] = dx;
      sg.v[signalIndex(protocol::kRouteSegment, "DeltaY")] = dy;
      sg.v[signalIndex(protocol::kRouteSegment, "Speed")] = (in.u8() % 80) * 0.125;
      routeFrame(protocol::kRouteSegment, sg, in);
    }
    if (in.u8() < 16) return;  // cut: the gap refuses it later
    protocol::SignalValues e;
    e.v[signalIndex(protocol::kRouteEnd, "RouteId")] = h.v[signalIndex(protocol::kRouteHeader, "RouteId")];
    e.v[signalIndex(protocol::kRouteEnd, "SegmentCount")] = n;
    e.v[signalIndex(protocol::kRouteEnd, "Checksum")] = in.u32();  // almost always wrong
    routeFrame(protocol::kRouteEnd, e, in);
  }
  void advance(FuzzInput& in) {
    const std::uint8_t sel = in.u8();
    if (sel < 224) {
      now_us += kT_us + (sel < 192 ? 0 : (sel - 208) * 1000);  // on time or a few ms off
    } else if (sel < 240) {
      now_us += static_cast<std::uint64_t>(in.u32());  // gap (a forward jump above 300 ms)
    } else if (sel < 248) {
      now_us -= in.u32();  // backwards (wraps below 0 like any unsigned clock would)
    } else {
      now_us = in.u64();
    }
    if (in.u8() < 8) clock.set_us(in.u64());  // the monotonic clock jumps too
  }

  void step() {
    const FuzzPath* before = &loop.path();
    const std::uint32_t accepted = loop.counters().routes_accepted;
    const bool pending = routes.pending();
    const bool adopted = adoptPendingRoute(loop, routes, now_us);
    FUZZ_CHECK(adopted == pending);  // an accepted route is always loaded
    if (adopted) FUZZ_CHECK(&loop.path() != before && loop.config().route_id == routes.routeIdInForce());
    if (!adopted) FUZZ_CHECK(&loop.path() == before);
    FUZZ_CHECK(loop.counters().routes_accepted == accepted);
    const StepOutput& out = loop.step(now_us);
    check(out);
    protocol::SignalValues v;
    FUZZ_CHECK(protocol::decodeFrame(protocol::kRouteStatus, routes.statusFrame(loop.routeProgress_m(), loop.windowAhead_m()), v) ==
               protocol::Status::Ok);
  }

  void check(const StepOutput& out) {
    const SafetyLimits& l = cfg.limits;
    FUZZ_CHECK(loop.configValid());
    FUZZ_CHECK(out.frame_count >= 0 && out.frame_count <= kMaxOutputFrames);
    bool steer_frame = false, speed_frame = false;
    for (int i = 0; i < out.frame_count; ++i) {
      const hal::CanFrame& f = out.frames[i];
      if (f.id == protocol::kSteeringCommand.id) {
        const auto d = protocol::decode<protocol::SteeringCommand>(f);
        FUZZ_CHECK(d.status == protocol::Status::Ok);
        FUZZ_CHECK(std::fabs(d.value.steer_rad) <= l.steer_max_rad + 0.5e-4 + kTol);
        steer_frame = true;
      } else if (f.id == protocol::kSpeedCommand.id) {
        const auto d = protocol::decode<protocol::SpeedCommand>(f);
        FUZZ_CHECK(d.status == protocol::Status::Ok);
        FUZZ_CHECK(d.value.speed_mps >= l.speed_min_mps - 0.5e-2 - kTol &&
                   d.value.speed_mps <= l.speed_max_mps + 0.5e-2 + kTol);
        speed_frame = true;
      } else if (f.id == protocol::kControllerStatus.id) {
        FUZZ_CHECK(protocol::decode<protocol::ControllerStatus>(f).status == protocol::Status::Ok);
      } else if (f.id == protocol::kControllerDiag.id) {
        const auto d = protocol::decode<protocol::ControllerDiag>(f);
        FUZZ_CHECK(d.status == protocol::Status::Ok);
        FUZZ_CHECK(d.value.state == out.state);
      } else if (f.id == protocol::kModelStatus.id) {
        // The identified offset stays inside its bound (plus the signal's resolution).
        const auto d = protocol::decode<protocol::ModelStatus>(f);
        FUZZ_CHECK(d.status == protocol::Status::Ok);
        FUZZ_CHECK(std::fabs(d.value.steer_offset_rad) <= cfg.adaptation.steer_offset_max_rad + 0.5e-5 + kTol);
      } else {
        FUZZ_CHECK(f.id == protocol::kHeartbeat.id);
        FUZZ_CHECK(protocol::decode<protocol::Heartbeat>(f).status == protocol::Status::Ok);
      }
    }
    FUZZ_CHECK(out.send_commands == loop.active());
    if (!out.send_commands) FUZZ_CHECK(!steer_frame && !speed_frame);
    const bool latched = loop.safeStopLatched();
    // only reset() or an accepted ResetSafeStop clears the latch
    if (prev_latched && loop.counters().safe_stop_resets == prev_resets) FUZZ_CHECK(latched);
    if (out.send_commands) {
      const Input u = out.command;
      FUZZ_CHECK(std::isfinite(u(kV)) && std::isfinite(u(kDelta)));
      FUZZ_CHECK(u(kV) >= l.speed_min_mps && u(kV) <= l.speed_max_mps);
      FUZZ_CHECK(std::fabs(u(kDelta)) <= l.steer_max_rad);
      FUZZ_CHECK(u == loop.lastCommand());
      if (prev_sent) {
        const double dv = u(kV) - prev(kV), dd = u(kDelta) - prev(kDelta);
        FUZZ_CHECK(dv <= l.accel_max_mps2 * kT_s + kTol && dv >= -l.decel_max_mps2 * kT_s - kTol);
        FUZZ_CHECK(std::fabs(dd) <= l.steer_rate_max_rps * kT_s + kTol);
        if (latched && prev_latched) FUZZ_CHECK(u(kV) <= prev(kV) + kTol);  // the ramp only goes down
      }
      // Active, or at the end of the open route holding at a standstill (speed 0).
      const protocol::EcuState running = loop.routeComplete() ? protocol::EcuState::RouteComplete : protocol::EcuState::Active;
      FUZZ_CHECK(out.state == (latched ? protocol::EcuState::SafeStop : running));
      if (loop.routeComplete() && !latched && prev_sent) FUZZ_CHECK(u(kV) <= prev(kV) + kTol);  // holding ramps down
      FUZZ_CHECK(steer_frame || (loop.counters().command_rejected > 0));
    } else {
      FUZZ_CHECK(out.state == protocol::EcuState::Standby || out.state == protocol::EcuState::Ready);
    }
    prev_resets = loop.counters().safe_stop_resets;
    prev_sent = out.send_commands;
    prev = out.command;
    prev_latched = latched;
  }
};

}  // namespace
}  // namespace lmpc::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace lmpc::fuzz;
  const auto h = std::make_unique<Harness>();  // a fresh loop per input
  FuzzInput in(data, size);
  int steps = 0;
  while (!in.empty() && steps < 24) {
    const std::uint8_t op = in.u8();
    switch (op % 8) {
      case 0:
        if (op < 128) h->rawFrame(in);
        else h->route(in);
        break;
      case 1: h->gnss(in); break;
      case 2: h->odometry(in); break;
      case 3:
        h->advance(in);
        h->step();
        ++steps;
        break;
      case 4:
        if (op < 64) {
          h->loop.reset();
          h->prev_sent = false;
          h->prev_latched = false;
        } else if (op < 128) {
          h->loop.requestSafeStop();
        } else if (op < 192) {
          h->busState(in);
        } else {
          h->request(in);
        }
        break;
      default:  // one regular period: all three inputs, then the step on time
        h->gnss(in);
        h->odometry(in);
        h->now_us += kT_us;
        h->step();
        ++steps;
        break;
    }
  }
  return 0;
}
