#include "protocol/messages.hpp"

#include <cmath>

namespace lmpc::protocol {
namespace {

// Binds struct fields to table signals by name; each Mapping static_asserts that all were found.
constexpr std::uint8_t idx(const FrameSpec& f, const char* name) { return signalIndex(f, name); }
template <class... I>
constexpr bool found(const FrameSpec& f, I... i) { return ((i < f.signal_count) && ...); }

template <class E>
E toEnum(double v) { return static_cast<E>(static_cast<std::uint8_t>(std::llround(v))); }
template <class U>
U toUnsigned(double v) { return static_cast<U>(std::llround(v)); }

template <class Msg> struct Mapping;

template <> struct Mapping<GnssPosition> {
  static constexpr const FrameSpec& f = kGnssPosition;
  static constexpr std::uint8_t kFix = idx(f, "FixQuality"), kX = idx(f, "PosX"), kY = idx(f, "PosY");
  static_assert(found(f, kFix, kX, kY));
  static void put(const GnssPosition& m, SignalValues& s) {
    s.v[kFix] = static_cast<double>(m.fix);
    s.v[kX] = m.x_m;
    s.v[kY] = m.y_m;
  }
  static GnssPosition get(const SignalValues& s) { return {s.v[kX], s.v[kY], toEnum<FixQuality>(s.v[kFix])}; }
};

template <> struct Mapping<GnssHeading> {
  static constexpr const FrameSpec& f = kGnssHeading;
  static constexpr std::uint8_t kQ = idx(f, "HeadingQuality"), kH = idx(f, "Heading"),
                                kAcc = idx(f, "HeadingAccuracy"), kEpoch = idx(f, "FrameEpoch");
  static_assert(found(f, kQ, kH, kAcc) && found(f, kEpoch));
  static void put(const GnssHeading& m, SignalValues& s) {
    s.v[kQ] = static_cast<double>(m.quality);
    s.v[kH] = m.heading_rad;
    s.v[kAcc] = m.heading_accuracy_rad;
    s.v[kEpoch] = m.frame_epoch;
  }
  static GnssHeading get(const SignalValues& s) {
    return {s.v[kH], s.v[kAcc], toEnum<HeadingQuality>(s.v[kQ]), static_cast<std::uint8_t>(s.v[kEpoch])};
  }
};

template <> struct Mapping<Odometry> {
  static constexpr const FrameSpec& f = kOdometry;
  static constexpr std::uint8_t kV = idx(f, "WheelSpeed"), kW = idx(f, "YawRate"), kD = idx(f, "SteerAngle");
  static_assert(found(f, kV, kW, kD));
  static void put(const Odometry& m, SignalValues& s) {
    s.v[kV] = m.wheel_speed_mps;
    s.v[kW] = m.yaw_rate_rps;
    s.v[kD] = m.steer_rad;
  }
  static Odometry get(const SignalValues& s) { return {s.v[kV], s.v[kW], s.v[kD]}; }
};

template <> struct Mapping<SteeringCommand> {
  static constexpr const FrameSpec& f = kSteeringCommand;
  static constexpr std::uint8_t kD = idx(f, "SteerAngleCmd");
  static_assert(found(f, kD));
  static void put(const SteeringCommand& m, SignalValues& s) { s.v[kD] = m.steer_rad; }
  static SteeringCommand get(const SignalValues& s) { return {s.v[kD]}; }
};

template <> struct Mapping<SpeedCommand> {
  static constexpr const FrameSpec& f = kSpeedCommand;
  static constexpr std::uint8_t kV = idx(f, "SpeedCmd");
  static_assert(found(f, kV));
  static void put(const SpeedCommand& m, SignalValues& s) { s.v[kV] = m.speed_mps; }
  static SpeedCommand get(const SignalValues& s) { return {s.v[kV]}; }
};

template <> struct Mapping<ControllerStatus> {
  static constexpr const FrameSpec& f = kControllerStatus;
  static constexpr std::uint8_t kVerdict = idx(f, "Verdict"), kStop = idx(f, "SafeStopRequest"),
                                kQp = idx(f, "QpStatus"), kFault = idx(f, "FaultFlags"),
                                kReasons = idx(f, "DriftReasons"), kDr = idx(f, "DeadReckoningTime"),
                                kIter = idx(f, "QpIterations"), kStep = idx(f, "StepTime"),
                                kOdo = idx(f, "OdometryImplausible");
  static_assert(found(f, kVerdict, kStop, kQp, kFault, kReasons, kDr, kIter, kStep, kOdo));
  static void put(const ControllerStatus& m, SignalValues& s) {
    s.v[kVerdict] = static_cast<double>(m.verdict);
    s.v[kStop] = m.safe_stop_request ? 1.0 : 0.0;
    s.v[kReasons] = static_cast<double>(m.drift_reasons);
    s.v[kQp] = static_cast<double>(m.qp_status);
    s.v[kDr] = m.dead_reckoning_s;
    s.v[kIter] = static_cast<double>(m.qp_iterations);
    s.v[kFault] = static_cast<double>(m.fault_flags);
    s.v[kStep] = static_cast<double>(m.step_time_us);
    s.v[kOdo] = m.odometry_implausible ? 1.0 : 0.0;
  }
  static ControllerStatus get(const SignalValues& s) {
    ControllerStatus m;
    m.verdict = toEnum<Verdict>(s.v[kVerdict]);
    m.safe_stop_request = s.v[kStop] != 0.0;
    m.drift_reasons = toUnsigned<std::uint16_t>(s.v[kReasons]);
    m.qp_status = toEnum<QpStatusCode>(s.v[kQp]);
    m.dead_reckoning_s = s.v[kDr];
    m.qp_iterations = toUnsigned<std::uint16_t>(s.v[kIter]);
    m.fault_flags = toUnsigned<std::uint8_t>(s.v[kFault]);
    m.step_time_us = toUnsigned<std::uint32_t>(s.v[kStep]);
    m.odometry_implausible = s.v[kOdo] != 0.0;
    return m;
  }
};

template <> struct Mapping<Heartbeat> {
  static constexpr const FrameSpec& f = kHeartbeat;
  static constexpr std::uint8_t kState = idx(f, "EcuState"), kUp = idx(f, "Uptime"),
                                kPeriod = idx(f, "ControlPeriod"), kBusOff = idx(f, "BusOffCount");
  static_assert(found(f, kState, kUp, kPeriod, kBusOff));
  static void put(const Heartbeat& m, SignalValues& s) {
    s.v[kState] = static_cast<double>(m.state);
    s.v[kUp] = static_cast<double>(m.uptime_ms);
    s.v[kPeriod] = static_cast<double>(m.control_period_ms);
    s.v[kBusOff] = static_cast<double>(m.bus_off_count);
  }
  static Heartbeat get(const SignalValues& s) {
    return {toEnum<EcuState>(s.v[kState]), toUnsigned<std::uint32_t>(s.v[kUp]),
            toUnsigned<std::uint8_t>(s.v[kPeriod]), toUnsigned<std::uint8_t>(s.v[kBusOff])};
  }
};

template <> struct Mapping<SilTick> {
  static constexpr const FrameSpec& f = kSilTick;
  static constexpr std::uint8_t kTime = idx(f, "SimTime");
  static_assert(found(f, kTime));
  static void put(const SilTick& m, SignalValues& s) { s.v[kTime] = static_cast<double>(m.sim_time_ms); }
  static SilTick get(const SignalValues& s) { return {toUnsigned<std::uint32_t>(s.v[kTime])}; }
};

template <> struct Mapping<VehicleRequest> {
  static constexpr const FrameSpec& f = kVehicleRequest;
  static constexpr std::uint8_t kEngage = idx(f, "Engage"), kOverride = idx(f, "DriverOverride"),
                                kReset = idx(f, "ResetSafeStop"), kLimit = idx(f, "SpeedLimit");
  static_assert(found(f, kEngage, kOverride, kReset, kLimit));
  static void put(const VehicleRequest& m, SignalValues& s) {
    s.v[kEngage] = m.engage ? 1.0 : 0.0;
    s.v[kOverride] = m.driver_override ? 1.0 : 0.0;
    s.v[kReset] = m.reset_safe_stop ? 1.0 : 0.0;
    s.v[kLimit] = m.speed_limit_mps;
  }
  static VehicleRequest get(const SignalValues& s) {
    return {s.v[kEngage] != 0.0, s.v[kOverride] != 0.0, s.v[kReset] != 0.0, s.v[kLimit]};
  }
};

template <> struct Mapping<ControllerDiag> {
  static constexpr const FrameSpec& f = kControllerDiag;
  static constexpr std::uint8_t kState = idx(f, "EcuState"), kReasons = idx(f, "NotReadyReasons"),
                                kLat = idx(f, "LateralError"), kHead = idx(f, "HeadingError"),
                                kTimeout = idx(f, "RequestTimeout"), kRejected = idx(f, "RequestRejected"),
                                kLimited = idx(f, "SpeedLimited"), kRoute = idx(f, "RouteId");
  static_assert(found(f, kState, kReasons, kLat, kHead, kTimeout, kRejected, kLimited, kRoute));
  static void put(const ControllerDiag& m, SignalValues& s) {
    s.v[kState] = static_cast<double>(m.state);
    s.v[kReasons] = static_cast<double>(m.not_ready_reasons);
    s.v[kLat] = m.lateral_error_m;
    s.v[kHead] = m.heading_error_rad;
    s.v[kTimeout] = m.request_timeout ? 1.0 : 0.0;
    s.v[kRejected] = m.request_rejected ? 1.0 : 0.0;
    s.v[kLimited] = m.speed_limited ? 1.0 : 0.0;
    s.v[kRoute] = static_cast<double>(m.route_id);
  }
  static ControllerDiag get(const SignalValues& s) {
    ControllerDiag m;
    m.state = toEnum<EcuState>(s.v[kState]);
    m.not_ready_reasons = toUnsigned<std::uint8_t>(s.v[kReasons]);
    m.lateral_error_m = s.v[kLat];
    m.heading_error_rad = s.v[kHead];
    m.request_timeout = s.v[kTimeout] != 0.0;
    m.request_rejected = s.v[kRejected] != 0.0;
    m.speed_limited = s.v[kLimited] != 0.0;
    m.route_id = toUnsigned<std::uint8_t>(s.v[kRoute]);
    return m;
  }
};

template <> struct Mapping<ModelStatus> {
  static constexpr const FrameSpec& f = kModelStatus;
  static constexpr std::uint8_t kOffset = idx(f, "SteerOffset"), kIdent = idx(f, "SteerOffsetIdentified"),
                                kBound = idx(f, "SteerOffsetAtBound");
  static_assert(found(f, kOffset, kIdent, kBound));
  static void put(const ModelStatus& m, SignalValues& s) {
    s.v[kOffset] = m.steer_offset_rad;
    s.v[kIdent] = m.steer_offset_identified ? 1.0 : 0.0;
    s.v[kBound] = m.steer_offset_at_bound ? 1.0 : 0.0;
  }
  static ModelStatus get(const SignalValues& s) { return {s.v[kOffset], s.v[kIdent] != 0.0, s.v[kBound] != 0.0}; }
};

template <class Msg>
EncodeResult encodeAs(const Msg& msg, std::uint8_t counter) {
  SignalValues s{};
  Mapping<Msg>::put(msg, s);
  EncodeResult r;
  r.status = encodeFrame(FrameOf<Msg>::spec, s, counter, r.frame);
  return r;
}

template <class Msg>
DecodeResult<Msg> finish(Status st, const SignalValues& s) {
  DecodeResult<Msg> r;
  r.status = st;
  if (st == Status::Ok) r.value = Mapping<Msg>::get(s);
  return r;
}

}  // namespace

EncodeResult encode(const GnssPosition& msg, std::uint8_t counter) { return encodeAs(msg, counter); }
EncodeResult encode(const GnssHeading& msg, std::uint8_t counter) { return encodeAs(msg, counter); }
EncodeResult encode(const Odometry& msg, std::uint8_t counter) { return encodeAs(msg, counter); }
EncodeResult encode(const SteeringCommand& msg, std::uint8_t counter) { return encodeAs(msg, counter); }
EncodeResult encode(const SpeedCommand& msg, std::uint8_t counter) { return encodeAs(msg, counter); }
EncodeResult encode(const ControllerStatus& msg, std::uint8_t counter) { return encodeAs(msg, counter); }
EncodeResult encode(const Heartbeat& msg, std::uint8_t counter) { return encodeAs(msg, counter); }
EncodeResult encode(const SilTick& msg, std::uint8_t counter) { return encodeAs(msg, counter); }
EncodeResult encode(const VehicleRequest& msg, std::uint8_t counter) { return encodeAs(msg, counter); }
EncodeResult encode(const ControllerDiag& msg, std::uint8_t counter) { return encodeAs(msg, counter); }
EncodeResult encode(const ModelStatus& msg, std::uint8_t counter) { return encodeAs(msg, counter); }

template <class Msg>
DecodeResult<Msg> decode(const hal::CanFrame& frame) {
  SignalValues s;
  const Status st = decodeFrame(FrameOf<Msg>::spec, frame, s);
  return finish<Msg>(st, s);
}

template <class Msg>
DecodeResult<Msg> decode(const hal::CanFrame& frame, E2eReceiver& rx) {
  SignalValues s;
  const Status st = receive(FrameOf<Msg>::spec, frame, rx, s);
  return finish<Msg>(st, s);
}

#define LMPC_PROTOCOL_INSTANTIATE(Msg)                                      \
  template DecodeResult<Msg> decode<Msg>(const hal::CanFrame&);             \
  template DecodeResult<Msg> decode<Msg>(const hal::CanFrame&, E2eReceiver&)
LMPC_PROTOCOL_INSTANTIATE(GnssPosition);
LMPC_PROTOCOL_INSTANTIATE(GnssHeading);
LMPC_PROTOCOL_INSTANTIATE(Odometry);
LMPC_PROTOCOL_INSTANTIATE(SteeringCommand);
LMPC_PROTOCOL_INSTANTIATE(SpeedCommand);
LMPC_PROTOCOL_INSTANTIATE(ControllerStatus);
LMPC_PROTOCOL_INSTANTIATE(Heartbeat);
LMPC_PROTOCOL_INSTANTIATE(SilTick);
LMPC_PROTOCOL_INSTANTIATE(VehicleRequest);
LMPC_PROTOCOL_INSTANTIATE(ControllerDiag);
LMPC_PROTOCOL_INSTANTIATE(ModelStatus);
#undef LMPC_PROTOCOL_INSTANTIATE

}  // namespace lmpc::protocol
