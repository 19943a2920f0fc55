// Routes from a planner at run time (docs/can.md, "Route transfer"): RouteHeader, RouteStart,
// RouteSegment x SegmentCount, RouteEnd. The points are collected into a static raw buffer,
// checked (E2E per frame, order, count, a CRC-32 over the whole route), conditioned like a
// loaded file into the standby one of two static ReferencePath buffers, and handed to the loop
// between two steps (takePending(); ControlLoop::adoptRoute()). A refused transfer leaves the
// route in force untouched; every refusal is counted in FaultCounters and reported in
// RouteStatus (LastRefusal; Transfers counts the transfers ended).
//
// A route longer than the buffers arrives as windows: each a transfer of its own (MoreFollows
// 1: no stop at its end; Continuation 1: the next window of the route in force, same RouteId;
// WindowStart: the arc length of its first point along the whole route), sent while the car is
// still on the previous window (RouteStatus.WindowAhead says how much is left).
#pragma once

#include <cstdint>

#include "app/fault_counters.hpp"
#include "control/route_conditioning.hpp"
#include "hal/can_frame.hpp"
#include "protocol/codec.hpp"
#include "protocol/frames.hpp"

namespace lmpc::app {

// RouteStatus.LastRefusal (protocol::kRouteRefusalNames).
enum class RouteRefusal : std::uint8_t {
  None = 0,
  BadE2e = 1,           // a route frame of the transfer failed its CRC, length or range checks
  OutOfOrder = 2,       // a frame not in the sequence header, start, segment 0, 1, ..., end
  WrongCount = 3,       // segments received differ from SegmentCount, or the two counts differ
  Checksum = 4,         // the CRC-32 over the route does not match RouteEnd.Checksum
  Conditioning = 5,     // the route conditioner refused the points (too few, too tight, ...)
  TooLong = 6,          // more segments than the receiver holds, or a lap sent as windows
  Timeout = 7,          // no route frame for kRouteFrameGapMs inside a transfer
  NotContinuation = 8,  // Continuation 1 with a RouteId that is not the route in force
  Count
};
enum class RouteRxState : std::uint8_t { Idle = 0, Receiving = 1, Accepted = 2, Refused = 3 };

// CRC-32 (IEEE 802.3, reflected, as zlib's crc32) fed byte by byte: 16-entry table, no heap.
class Crc32 {
 public:
  void add(std::uint8_t b) {
    c_ = kTable[(c_ ^ b) & 0xFu] ^ (c_ >> 4);
    c_ = kTable[(c_ ^ (b >> 4)) & 0xFu] ^ (c_ >> 4);
  }
  void addLe(std::uint32_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) add(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  std::uint32_t value() const { return c_ ^ 0xFFFFFFFFu; }

 private:
  static constexpr std::uint32_t kTable[16] = {
      0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u, 0x4DB26158u, 0x5005713Cu,
      0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu, 0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu};
  std::uint32_t c_ = 0xFFFFFFFFu;
};

// A route the loop can take between two steps.
template <class PathT>
struct RouteHandover {
  const PathT* path = nullptr;
  std::uint8_t route_id = 0;
  bool continuation = false;   // the next window of the route in force
  Scalar window_start_m = 0;   // arc length of the path's first sample along the whole route
  bool more_follows = false;   // a window: the route goes on past its end
  std::uint8_t frame_epoch = 0;  // the GNSS frame epoch of the points (RouteHeader.FrameEpoch)
};

// RawCapacity: points per transfer (at most 4095, the SegmentCount field). The conditioner's
// scratch and the raw points are sized by it; the two paths by PathT.
template <class PathT, int RawCapacity>
class RouteReceiver {
  static_assert(RawCapacity >= 3 && RawCapacity <= 4095, "SegmentCount is a 12-bit field");

 public:
  static constexpr int kRawCapacity = RawCapacity;
  using Handover = RouteHandover<PathT>;

  // options: the conditioning of the loaded file (wheelbase, steering limit, spacing, limits);
  // the receiver sets closed, the profile (File) and stop_at_end per transfer.
  RouteReceiver(FaultCounters& counters, const RouteOptions& options, std::uint8_t route_id_in_force)
      : c_(counters), opt_(options), active_id_(route_id_in_force) {}
  // No route in force (lmpc-ecu without --path): RouteStatus.NoRoute is 1 until a route is taken,
  // and a Continuation has nothing to continue (NotContinuation).
  void startWithoutRoute() { have_route_ = false; }
  RouteReceiver(const RouteReceiver&) = delete;
  RouteReceiver& operator=(const RouteReceiver&) = delete;

  static bool isRouteFrame(std::uint32_t id) {
    return id == protocol::kRouteHeader.id || id == protocol::kRouteStart.id || id == protocol::kRouteSegment.id ||
           id == protocol::kRouteEnd.id;
  }

  // One received frame (ids other than the route frames are ignored and return false).
  bool onFrame(const hal::CanFrame& f, std::uint64_t now_us) {
    const protocol::FrameSpec* spec = routeSpec(f.id);
    if (spec == nullptr) return false;
    protocol::SignalValues v;
    if (protocol::decodeFrame(*spec, f, v) != protocol::Status::Ok) {
      if (state_ == RouteRxState::Receiving) refuse(RouteRefusal::BadE2e);
      else bump(c_.route_frames_ignored);
      return true;
    }
    last_frame_us_ = now_us;
    if (spec == &protocol::kRouteHeader) onHeader(v);
    else if (state_ != RouteRxState::Receiving) bump(c_.route_frames_ignored);  // no transfer open
    else if (spec == &protocol::kRouteStart) onStart(v);
    else if (spec == &protocol::kRouteSegment) onSegment(v);
    else onEnd(v);
    return true;
  }

  // Once per period: a transfer with no frame for kRouteFrameGapMs is refused (Timeout).
  void poll(std::uint64_t now_us) {
    if (state_ == RouteRxState::Receiving && now_us > last_frame_us_ &&
        now_us - last_frame_us_ > std::uint64_t{protocol::kRouteFrameGapMs} * 1000u)
      refuse(RouteRefusal::Timeout);
  }

  // The accepted route not yet taken (false: none). After this the loop must use h.path: its
  // buffer is the one in force, the next transfer conditions into the other one.
  bool takePending(RouteHandover<PathT>& h) {
    if (!pending_) return false;
    pending_ = false;
    in_force_ = standby();
    active_id_ = pending_h_.route_id;
    have_route_ = true;
    h = pending_h_;
    h.path = &paths_[in_force_];
    return true;
  }

  RouteRxState state() const { return state_; }
  RouteRefusal lastRefusal() const { return last_refusal_; }
  std::uint8_t refusedRouteId() const { return refused_id_; }
  std::uint32_t transfersEnded() const { return transfers_; }
  std::uint8_t routeIdInForce() const { return active_id_; }
  const RouteReport& lastReport() const { return report_; }  // of the last conditioning
  bool pending() const { return pending_; }
  // The frame epoch of the accepted route not yet taken (meaningful while pending()).
  std::uint8_t pendingFrameEpoch() const { return pending_h_.frame_epoch; }
  bool hasRouteInForce() const { return have_route_; }

  // RouteStatus of this step: progress_m along the whole route, ahead_m left in the window.
  hal::CanFrame statusFrame(Scalar progress_m, Scalar ahead_m) {
    const protocol::FrameSpec& s = protocol::kRouteStatus;
    protocol::SignalValues v;
    v.v[protocol::signalIndex(s, "RouteId")] = active_id_;
    v.v[protocol::signalIndex(s, "RouteRxState")] = static_cast<double>(state_);
    v.v[protocol::signalIndex(s, "LastRefusal")] = static_cast<double>(last_refusal_);
    v.v[protocol::signalIndex(s, "Transfers")] = transfers_ & 0x3Fu;
    v.v[protocol::signalIndex(s, "Progress")] = saturate(progress_m, 838860.7);
    v.v[protocol::signalIndex(s, "WindowAhead")] = std::floor(saturate(ahead_m, 255));
    v.v[protocol::signalIndex(s, "NoRoute")] = have_route_ ? 0 : 1;
    hal::CanFrame f;
    if (protocol::encodeFrame(s, v, tx_counter_, f) != protocol::Status::Ok) {
      bump(c_.command_rejected);
      return hal::CanFrame{};
    }
    tx_counter_ = protocol::nextCounter(tx_counter_);
    return f;
  }

 private:
  static const protocol::FrameSpec* routeSpec(std::uint32_t id) {
    if (id == protocol::kRouteHeader.id) return &protocol::kRouteHeader;
    if (id == protocol::kRouteStart.id) return &protocol::kRouteStart;
    if (id == protocol::kRouteSegment.id) return &protocol::kRouteSegment;
    if (id == protocol::kRouteEnd.id) return &protocol::kRouteEnd;
    return nullptr;
  }
  static double saturate(Scalar v, double hi) {
    const double d = static_cast<double>(v);
    return d > 0 ? (d < hi ? d : hi) : 0.0;  // NaN as 0
  }
  static double get(const protocol::SignalValues& v, const protocol::FrameSpec& s, const char* name) {
    return v.v[protocol::signalIndex(s, name)];
  }
  static std::int64_t raw(const protocol::SignalValues& v, const protocol::FrameSpec& s, const char* name) {
    const protocol::SignalSpec& sig = s.signals[protocol::signalIndex(s, name)];
    return protocol::roundToInt((v.v[protocol::signalIndex(s, name)] - sig.offset) / sig.factor);
  }
  int standby() const { return in_force_ == 0 ? 1 : 0; }

  void onHeader(const protocol::SignalValues& v) {
    const protocol::FrameSpec& s = protocol::kRouteHeader;
    if (state_ == RouteRxState::Receiving) refuse(RouteRefusal::OutOfOrder);  // a new header mid-transfer
    id_ = static_cast<std::uint8_t>(raw(v, s, "RouteId"));
    closed_ = raw(v, s, "Closed") != 0;
    more_ = raw(v, s, "MoreFollows") != 0;
    cont_ = raw(v, s, "Continuation") != 0;
    epoch_ = static_cast<std::uint8_t>(raw(v, s, "FrameEpoch"));
    count_ = static_cast<int>(raw(v, s, "SegmentCount"));
    const std::int64_t start_raw = raw(v, s, "WindowStart");
    window_start_m_ = static_cast<Scalar>(get(v, s, "WindowStart"));
    state_ = RouteRxState::Receiving;
    have_start_ = false;
    next_ = 0;
    crc_ = Crc32{};
    crc_.add(id_);
    crc_.add(static_cast<std::uint8_t>((closed_ ? 1u : 0u) | (more_ ? 2u : 0u) | (cont_ ? 4u : 0u) |
                                       static_cast<unsigned>(epoch_ << 3)));
    crc_.addLe(static_cast<std::uint32_t>(count_), 2);
    crc_.addLe(static_cast<std::uint32_t>(start_raw), 4);
    if (count_ > RawCapacity || (closed_ && (more_ || cont_))) refuse(RouteRefusal::TooLong);
    else if (cont_ && (!have_route_ || id_ != active_id_)) refuse(RouteRefusal::NotContinuation);
  }

  void onStart(const protocol::SignalValues& v) {
    if (have_start_ || next_ != 0) {
      refuse(RouteRefusal::OutOfOrder);
      return;
    }
    x_mm_ = raw(v, protocol::kRouteStart, "StartX");
    y_mm_ = raw(v, protocol::kRouteStart, "StartY");
    crc_.addLe(static_cast<std::uint32_t>(x_mm_), 4);
    crc_.addLe(static_cast<std::uint32_t>(y_mm_), 4);
    have_start_ = true;
  }

  void onSegment(const protocol::SignalValues& v) {
    const protocol::FrameSpec& s = protocol::kRouteSegment;
    const int index = static_cast<int>(raw(v, s, "SegmentIndex"));
    const std::int64_t dx = raw(v, s, "DeltaX"), dy = raw(v, s, "DeltaY"), sp = raw(v, s, "Speed");
    if (have_start_ && next_ > 0 && index == next_ - 1 && dx == last_dx_ && dy == last_dy_ && sp == last_sp_) {
      bump(c_.route_duplicates);  // the same segment again (a sender's retry): ignored
      return;
    }
    if (!have_start_ || index != next_) {
      refuse(RouteRefusal::OutOfOrder);
      return;
    }
    if (next_ >= count_) {
      refuse(RouteRefusal::WrongCount);
      return;
    }
    x_mm_ += dx;
    y_mm_ += dy;
    x_[next_] = static_cast<Scalar>(static_cast<double>(x_mm_) * 1e-3);
    y_[next_] = static_cast<Scalar>(static_cast<double>(y_mm_) * 1e-3);
    v_[next_] = static_cast<Scalar>(static_cast<double>(sp) * s.signals[signalIndex(s, "Speed")].factor);
    crc_.addLe(static_cast<std::uint32_t>(index), 2);
    crc_.addLe(static_cast<std::uint32_t>(dx), 2);
    crc_.addLe(static_cast<std::uint32_t>(dy), 2);
    crc_.add(static_cast<std::uint8_t>(sp));
    last_dx_ = dx;
    last_dy_ = dy;
    last_sp_ = sp;
    ++next_;
  }

  void onEnd(const protocol::SignalValues& v) {
    const protocol::FrameSpec& s = protocol::kRouteEnd;
    if (static_cast<std::uint8_t>(raw(v, s, "RouteId")) != id_ || !have_start_) {
      refuse(RouteRefusal::OutOfOrder);
      return;
    }
    if (static_cast<int>(raw(v, s, "SegmentCount")) != count_ || next_ != count_) {
      refuse(RouteRefusal::WrongCount);
      return;
    }
    if (static_cast<std::uint32_t>(raw(v, s, "Checksum")) != crc_.value()) {
      refuse(RouteRefusal::Checksum);
      return;
    }
    condition();
  }

  // Like a loaded file: the same conditioner and checks, into the standby buffer.
  void condition() {
    pending_ = false;  // a route not yet taken is replaced: its buffer is written now
    RouteOptions o = opt_;
    o.closed = closed_ ? ClosedMode::Closed : ClosedMode::Open;
    o.profile = SpeedProfile::File;
    o.stop_at_end = !more_;
    RouteInput in;
    in.x_m = x_;
    in.y_m = y_;
    in.v_mps = v_;
    in.n = count_;
    PathT& target = paths_[standby()];
    report_ = conditioner_.condition(in, o, target);
    if (report_.status != PathStatus::Ok) {
      refuse(RouteRefusal::Conditioning);
      return;
    }
    pending_h_ = RouteHandover<PathT>{};
    pending_h_.route_id = id_;
    pending_h_.continuation = cont_;
    pending_h_.window_start_m = window_start_m_;
    pending_h_.more_follows = more_;
    pending_h_.frame_epoch = epoch_;
    pending_ = true;
    state_ = RouteRxState::Accepted;
    last_refusal_ = RouteRefusal::None;
    ++transfers_;
    bump(c_.routes_accepted);
  }

  void refuse(RouteRefusal r) {
    state_ = RouteRxState::Refused;
    last_refusal_ = r;
    ++transfers_;
    refused_id_ = id_;
    switch (r) {
      case RouteRefusal::BadE2e: bump(c_.route_refused_e2e); break;
      case RouteRefusal::OutOfOrder: bump(c_.route_refused_order); break;
      case RouteRefusal::WrongCount: bump(c_.route_refused_count); break;
      case RouteRefusal::Checksum: bump(c_.route_refused_checksum); break;
      case RouteRefusal::Conditioning: bump(c_.route_refused_conditioning); break;
      case RouteRefusal::TooLong: bump(c_.route_refused_too_long); break;
      case RouteRefusal::Timeout: bump(c_.route_refused_timeout); break;
      case RouteRefusal::NotContinuation: bump(c_.route_refused_continuation); break;
      case RouteRefusal::None:
      case RouteRefusal::Count: break;
    }
  }

  FaultCounters& c_;
  RouteOptions opt_;
  RouteRxState state_ = RouteRxState::Idle;
  RouteRefusal last_refusal_ = RouteRefusal::None;
  std::uint8_t refused_id_ = 0;
  std::uint8_t active_id_ = 0;
  std::uint8_t tx_counter_ = 0;
  std::uint32_t transfers_ = 0;  // transfers ended, accepted or refused
  // The transfer in progress.
  std::uint8_t id_ = 0;
  bool closed_ = false, more_ = false, cont_ = false, have_start_ = false;
  std::uint8_t epoch_ = 0;
  int count_ = 0, next_ = 0;
  Scalar window_start_m_ = 0;
  std::int64_t x_mm_ = 0, y_mm_ = 0;
  std::int64_t last_dx_ = 0, last_dy_ = 0, last_sp_ = 0;
  std::uint64_t last_frame_us_ = 0;
  Crc32 crc_;
  Scalar x_[RawCapacity] = {}, y_[RawCapacity] = {}, v_[RawCapacity] = {};
  RouteConditioner<RawCapacity> conditioner_;
  RouteReport report_;
  // The two route buffers: in_force_ is the loop's (-1: the route given at start-up, not here).
  PathT paths_[2];
  int in_force_ = -1;
  bool have_route_ = true;  // false: started without one, none taken yet
  bool pending_ = false;
  RouteHandover<PathT> pending_h_;
};

}  // namespace lmpc::app
