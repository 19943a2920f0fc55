// The planner's side of the route transfer in tests: points -> RouteHeader, RouteStart,
// RouteSegment..., RouteEnd, encoded through the frame tables by signal name. The CRC-32 is
// computed here bit by bit (not with the receiver's table), over the bytes docs/can.md lists.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "hal/can_frame.hpp"
#include "protocol/codec.hpp"
#include "protocol/frames.hpp"

namespace lmpc::app::test {

inline std::uint32_t crc32Bitwise(const std::vector<std::uint8_t>& bytes) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::uint8_t b : bytes) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c & 1u) != 0 ? (c >> 1) ^ 0xEDB88320u : c >> 1;
  }
  return c ^ 0xFFFFFFFFu;
}

struct RoutePoint {
  double x_m, y_m, v_mps;
};

struct RouteTransfer {
  std::uint8_t route_id = 1;
  bool closed = false, more_follows = false, continuation = false;
  double window_start_m = 0;
  std::vector<RoutePoint> points;
  std::uint8_t frame_epoch = 0;  // RouteHeader.FrameEpoch: the GNSS frame the points are in
};

class RouteSender {
 public:
  // The frames of one transfer, in order. checksum_xor flips bits of the CRC sent.
  std::vector<hal::CanFrame> frames(const RouteTransfer& t, std::uint32_t checksum_xor = 0) {
    std::vector<hal::CanFrame> out;
    std::vector<std::uint8_t> b;
    auto le = [&b](std::int64_t v, int n) {
      for (int i = 0; i < n; ++i) b.push_back(static_cast<std::uint8_t>((static_cast<std::uint64_t>(v) >> (8 * i)) & 0xFFu));
    };
    const int n = static_cast<int>(t.points.size());
    const std::int64_t ws = std::llround(t.window_start_m / 0.1);
    b.push_back(t.route_id);
    b.push_back(static_cast<std::uint8_t>((t.closed ? 1 : 0) | (t.more_follows ? 2 : 0) | (t.continuation ? 4 : 0) |
                                          ((t.frame_epoch & 0xF) << 3)));
    le(n, 2);
    le(ws, 4);
    out.push_back(make(protocol::kRouteHeader, {{"RouteId", double(t.route_id)}, {"Closed", t.closed ? 1.0 : 0.0},
                                                 {"MoreFollows", t.more_follows ? 1.0 : 0.0},
                                                 {"Continuation", t.continuation ? 1.0 : 0.0},
                                                 {"SegmentCount", double(n)}, {"WindowStart", double(ws) * 0.1},
                                                 {"FrameEpoch", double(t.frame_epoch)}}));
    const std::int64_t x0 = n > 0 ? std::llround(t.points[0].x_m * 1000) : 0;
    const std::int64_t y0 = n > 0 ? std::llround(t.points[0].y_m * 1000) : 0;
    le(x0, 4);
    le(y0, 4);
    out.push_back(make(protocol::kRouteStart, {{"StartX", double(x0) * 1e-3}, {"StartY", double(y0) * 1e-3}}));
    std::int64_t px = x0, py = y0;
    for (int i = 0; i < n; ++i) {
      const std::int64_t x = std::llround(t.points[i].x_m * 1000), y = std::llround(t.points[i].y_m * 1000);
      const std::int64_t sp = std::llround(t.points[i].v_mps / 0.125);
      const std::int64_t dx = x - px, dy = y - py;
      px = x;
      py = y;
      le(i, 2);
      le(dx, 2);
      le(dy, 2);
      le(sp, 1);
      out.push_back(make(protocol::kRouteSegment, {{"SegmentIndex", double(i)}, {"DeltaX", double(dx) * 1e-3},
                                                    {"DeltaY", double(dy) * 1e-3}, {"Speed", double(sp) * 0.125}}));
    }
    const std::uint32_t crc = crc32Bitwise(b) ^ checksum_xor;
    out.push_back(make(protocol::kRouteEnd, {{"RouteId", double(t.route_id)}, {"SegmentCount", double(n)},
                                              {"Checksum", double(crc)}}));
    return out;
  }

  struct Named {
    const char* name;
    double phys;
  };
  hal::CanFrame make(const protocol::FrameSpec& spec, std::initializer_list<Named> values) {
    protocol::SignalValues v;
    for (const Named& e : values) v.v[protocol::signalIndex(spec, e.name)] = e.phys;
    std::uint8_t& ctr = counter(spec.id);
    hal::CanFrame f;
    protocol::encodeFrame(spec, v, ctr, f);  // id 0, len 0 on a value out of range: refused as bad E2E
    ctr = protocol::nextCounter(ctr);
    return f;
  }

 private:
  std::uint8_t& counter(std::uint32_t id) { return counters_[id & 3u]; }
  std::uint8_t counters_[4] = {};
};

// An open route along a smooth curve, one point every step_m, at speed v.
inline std::vector<RoutePoint> arcPoints(int n, double step_m, double radius_m, double v_mps, double x0 = 0,
                                         double y0 = 0) {
  std::vector<RoutePoint> p;
  for (int i = 0; i < n; ++i) {
    const double a = i * step_m / radius_m;
    p.push_back({x0 + radius_m * std::sin(a), y0 + radius_m * (1 - std::cos(a)), v_mps});
  }
  return p;
}

}  // namespace lmpc::app::test
