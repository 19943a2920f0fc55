#include "app/input_stage.hpp"

#include <limits>

namespace lmpc::app {

namespace {

void countRejection(protocol::Status s, FaultCounters& c) {
  using protocol::Status;
  switch (s) {
    case Status::UnknownId: bump(c.unknown_id); break;
    case Status::WrongLength: bump(c.wrong_length); break;
    case Status::BadCrc: bump(c.bad_crc); break;
    case Status::CounterRepeated: bump(c.counter_repeated); break;
    case Status::CounterJump: bump(c.counter_jump); break;
    case Status::OutOfRange: bump(c.out_of_range); break;
    case Status::Ok:
    case Status::NonFinite:  // encode only
    case Status::Timeout:    // counted by take()
      break;
  }
}

bool positionUsable(const protocol::GnssPosition& p) {
  return p.fix != protocol::FixQuality::NoFix && p.fix != protocol::FixQuality::DeadReckoning;
}

}  // namespace

InputStage::InputStage() {
  for (int i = 0; i < kInputCount; ++i) timeout_ms_[i] = kInputTiming[i].timeout_ms;
  req_timeout_ms_ = kRequestTiming.timeout_ms;
}

void InputStage::onFrame(const hal::CanFrame& frame_in, std::uint64_t rx_us, FaultCounters& c) {
  hal::CanFrame frame = frame_in;
  int i = -1;
  if (frame.id == protocol::kGnssPosition.id) i = 0;
  else if (frame.id == protocol::kGnssHeading.id) i = 1;
  else if (frame.id == protocol::kOdometry.id) i = 2;
  // Receive stamps never run backwards per input: a stamp behind the last accepted one is raised.
  const bool is_request = frame.id == protocol::kVehicleRequest.id;
  const bool have_prev = is_request ? req_ever_ : (i >= 0 && ever_[i]);
  const std::uint64_t prev_us = is_request ? req_stamp_us_ : (i >= 0 ? stamp_us_[i] : 0);
  const bool behind = have_prev && rx_us < prev_us;
  frame.stamp_us = behind ? prev_us : rx_us;
  protocol::Status s = protocol::Status::UnknownId;
  if (i == 0) {
    const auto d = protocol::decode<protocol::GnssPosition>(frame, rx_[i]);
    s = d.status;
    if (s == protocol::Status::Ok) pos_ = d.value;
  } else if (i == 1) {
    const auto d = protocol::decode<protocol::GnssHeading>(frame, rx_[i]);
    s = d.status;
    if (s == protocol::Status::Ok) heading_ = d.value;
  } else if (i == 2) {
    const auto d = protocol::decode<protocol::Odometry>(frame, rx_[i]);
    s = d.status;
    if (s == protocol::Status::Ok) odo_ = d.value;
  } else if (is_request) {
    const auto d = protocol::decode<protocol::VehicleRequest>(frame, req_rx_);
    countRejection(d.status, c);
    if (d.status != protocol::Status::Ok) {
      req_rejected_ = true;
      return;
    }
    if (behind) bump(c.stamp_behind);
    req_stamp_us_ = frame.stamp_us;
    const protocol::VehicleRequest& r = d.value;
    if (!req_stale_) {  // edges only between frames of one unbroken sequence
      if (r.engage && !req_prev_engage_) req_engage_rise_ = true;
      if (r.reset_safe_stop && !req_prev_reset_) req_reset_rise_ = true;
    }
    if (r.driver_override) req_override_seen_ = true;
    req_prev_engage_ = r.engage;
    req_prev_reset_ = r.reset_safe_stop;
    req_ = r;
    req_ever_ = true;
    req_stale_ = false;
    return;
  }
  countRejection(s, c);
  if (i < 0) return;
  if (s == protocol::Status::Ok) {
    if (behind) bump(c.stamp_behind);
    stamp_us_[i] = frame.stamp_us;
    fresh_[i] = true;
    ever_[i] = true;
    if (i < 2) pairGnss(i, c);
  } else {
    rejected_[i] = true;
  }
}

// A stamp after the step's time (a clock that jumped, a wrong stamp) would keep its input from
// ever timing out: it is pulled back to now_us, once, and counted.
void InputStage::clampFutureStamps(std::uint64_t now_us, FaultCounters& c) {
  for (int i = 0; i < kInputCount; ++i) {
    if (!ever_[i] || stamp_us_[i] <= now_us) continue;
    stamp_us_[i] = now_us;
    if (rx_[i].last_valid_us > now_us) rx_[i].last_valid_us = now_us;
    bump(c.stamp_future);
  }
  if (pair_us_ > now_us) pair_us_ = now_us;  // its stamps were pulled back above
  if (req_ever_ && req_stamp_us_ > now_us) {
    req_stamp_us_ = now_us;
    if (req_rx_.last_valid_us > now_us) req_rx_.last_valid_us = now_us;
    bump(c.stamp_future);
  }
}

// Position and heading become one fix as soon as the second of the two arrives within
// kGnssPairWindowMs of the first, wherever the steps fall between them (the fix is taken at the
// next step). A half whose partner does not come in time is dropped and counted: when the other
// half arrives too late, or when a newer frame of its own kind replaces it.
void InputStage::pairGnss(int i, FaultCounters& c) {
  const int o = 1 - i;
  if (pending_[i]) bump(c.gnss_unpaired);  // the previous one never found its partner
  pending_[i] = true;
  if (!pending_[o]) return;
  const std::uint64_t gap_us = stamp_us_[i] > stamp_us_[o] ? stamp_us_[i] - stamp_us_[o] : stamp_us_[o] - stamp_us_[i];
  if (gap_us > std::uint64_t{kGnssPairWindowMs} * 1000u) {
    pending_[o] = false;
    bump(c.gnss_unpaired);
    return;
  }
  pending_[0] = pending_[1] = false;
  pair_arrived_ = true;
  pair_us_ = stamp_us_[i] < stamp_us_[o] ? stamp_us_[i] : stamp_us_[o];  // the first is nearest the epoch
  pair_pos_ = pos_;
  pair_heading_ = heading_;
}

InputSnapshot InputStage::take(std::uint64_t now_us, bool check_timeouts, FaultCounters& c) {
  InputSnapshot s;
  clampFutureStamps(now_us, c);
  bool timed_out[kInputCount] = {};
  if (check_timeouts) {
    for (int i = 0; i < kInputCount; ++i) {
      const std::uint32_t before = rx_[i].timeouts;
      timed_out[i] = protocol::checkTimeout(rx_[i], timeout_ms_[i], now_us) == protocol::Status::Timeout;
      if (rx_[i].timeouts != before) bump(i == 2 ? c.odometry_timeouts : c.gnss_timeouts);
    }
  }
  s.gnss_timeout = timed_out[0] || timed_out[1];
  s.odometry_timeout = timed_out[2] || !ever_[2];
  s.gnss_rejected = rejected_[0] || rejected_[1];
  s.odometry_rejected = rejected_[2];

  const bool gnss_arrived = pair_arrived_;
  pair_arrived_ = false;
  const bool gnss_fix = positionUsable(pair_pos_) && pair_heading_.quality != protocol::HeadingQuality::None;
  const std::uint64_t pair_us = pair_us_;
  const std::uint64_t pair_age_us = now_us - pair_us;  // stamps are at most now_us (above)
  s.gnss_too_old = gnss_arrived && gnss_fix && pair_age_us > std::uint64_t{kInputTiming[0].max_age_ms} * 1000u;
  if (s.gnss_too_old) bump(c.gnss_too_old);
  s.gnss_fresh = gnss_arrived && gnss_fix && !s.gnss_timeout && !s.gnss_too_old;
  if (gnss_arrived && !gnss_fix) bump(c.gnss_no_fix);
  if (s.gnss_fresh) {
    s.gnss_pose = State(static_cast<Scalar>(pair_pos_.x_m), static_cast<Scalar>(pair_pos_.y_m),
                        static_cast<Scalar>(pair_heading_.heading_rad));
    s.gnss_age_us = pair_age_us;
    have_fix_ = true;
    fix_pose_ = s.gnss_pose;
    fix_stamp_us_ = pair_us;
    fix_epoch_ = pair_heading_.frame_epoch;
  } else {
    s.gnss_pose.setConstant(std::numeric_limits<Scalar>::quiet_NaN());
  }
  if (have_fix_) {
    s.last_fix_pose = fix_pose_;
    s.fix_frame_epoch = fix_epoch_;
    s.fix_age_us = now_us > fix_stamp_us_ ? now_us - fix_stamp_us_ : 0;
  }
  s.gnss_between_fixes = !s.gnss_fresh && !gnss_arrived && !s.gnss_rejected && !s.gnss_timeout && have_fix_ &&
                         s.fix_age_us <= std::uint64_t{kInputTiming[0].timeout_ms} * 1000u;
  // Odometry is held for up to its timeout: a frame landing just after the step is not lost.
  s.odometry_fresh = fresh_[2];
  s.odometry.valid = ever_[2] && !s.odometry_timeout;
  s.odometry.wheel_speed_mps = static_cast<Scalar>(odo_.wheel_speed_mps);
  s.odometry.yaw_rate_rps = static_cast<Scalar>(odo_.yaw_rate_rps);
  s.measured_steer_rad = static_cast<Scalar>(odo_.steer_rad);
  if (ever_[2]) s.odometry_age_us = now_us - stamp_us_[2];
  s.odometry_recent = s.odometry.valid && s.odometry_age_us <= std::uint64_t{kInputTiming[2].max_age_ms} * 1000u;

  for (int i = 0; i < kInputCount; ++i) fresh_[i] = rejected_[i] = false;
  return s;
}

RequestSnapshot InputStage::takeRequest(std::uint64_t now_us) {
  RequestSnapshot s;
  s.ever = req_ever_;
  s.rejected = req_rejected_;
  if (req_ever_ && !req_stale_) {
    const std::uint32_t before = req_rx_.timeouts;
    if (protocol::checkTimeout(req_rx_, req_timeout_ms_, now_us) == protocol::Status::Timeout) {
      req_stale_ = true;
      s.timed_out_now = req_rx_.timeouts != before;
      req_prev_engage_ = req_prev_reset_ = true;  // the next sequence arms nothing by itself
      req_engage_rise_ = req_reset_rise_ = false;
    }
  }
  s.present = req_ever_ && !req_stale_;
  if (s.present) {
    s.engage = req_.engage;
    s.engage_rise = req_engage_rise_;
    s.driver_override = req_.driver_override || req_override_seen_;
    s.reset_rise = req_reset_rise_;
    s.speed_limit_mps = static_cast<Scalar>(req_.speed_limit_mps);
  }
  req_rejected_ = req_engage_rise_ = req_reset_rise_ = req_override_seen_ = false;
  return s;
}

void InputStage::restartTimeouts(std::uint64_t now_us) {
  for (protocol::E2eReceiver& rx : rx_) {
    if (rx.last_valid_us < now_us) rx.last_valid_us = now_us;
  }
}

void InputStage::clearValues() {
  for (int i = 0; i < kInputCount; ++i) {
    rx_[i].have_counter = false;
    rx_[i].timed_out = false;
    fresh_[i] = rejected_[i] = ever_[i] = false;
  }
  pending_[0] = pending_[1] = false;
  pair_arrived_ = false;
  have_fix_ = false;
  pos_ = protocol::GnssPosition{};
  heading_ = protocol::GnssHeading{};
  odo_ = protocol::Odometry{};
}

}  // namespace lmpc::app
