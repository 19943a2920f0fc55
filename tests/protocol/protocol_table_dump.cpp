// Prints the frame tables and a set of encoded sample frames as JSON, for test_dbc.py to check
// against docs/lmpc.dbc with canmatrix. Sample values are chosen here, not read back.
#include <cstdio>
#include <initializer_list>
#include <iterator>

#include "protocol/messages.hpp"

namespace {

using namespace lmpc::protocol;

struct Expect {
  const char* signal;
  double phys;
};

void printFrames() {
  std::printf("\"frames\": [\n");
  for (std::size_t i = 0; i < std::size(kFrames); ++i) {
    const FrameSpec& f = *kFrames[i];
    std::printf("  {\"name\": \"%s\", \"id\": %u, \"dlc\": %u, \"period_ms\": %u, \"timeout_ms\": %u, "
                "\"data_id\": %u, \"sender\": \"%s\", \"signals\": [\n",
                f.name, static_cast<unsigned>(f.id), f.dlc, f.period_ms, f.timeout_ms, f.data_id, f.sender);
    for (std::uint8_t k = 0; k < f.signal_count; ++k) {
      const SignalSpec& s = f.signals[k];
      std::printf("    {\"name\": \"%s\", \"start_bit\": %u, \"length\": %u, \"is_signed\": %s, "
                  "\"factor\": %.17g, \"offset\": %.17g, \"min\": %.17g, \"max\": %.17g, \"unit\": \"%s\", "
                  "\"values\": {",
                  s.name, s.start_bit, s.length, s.is_signed ? "true" : "false", s.factor, s.offset, s.min,
                  s.max, s.unit);
      for (std::uint8_t e = 0; e < s.value_count; ++e)
        std::printf("%s\"%d\": \"%s\"", e ? ", " : "", static_cast<int>(s.values[e].value), s.values[e].name);
      std::printf("}}%s\n", k + 1 < f.signal_count ? "," : "");
    }
    std::printf("  ]}%s\n", i + 1 < std::size(kFrames) ? "," : "");
  }
  std::printf("],\n");
}

bool first_sample = true;

template <class Msg>
void sample(const Msg& msg, std::uint8_t counter, std::initializer_list<Expect> expect) {
  const EncodeResult r = encode(msg, counter);
  if (r.status != Status::Ok) {
    std::fprintf(stderr, "sample of %s failed to encode: %s\n", FrameOf<Msg>::spec.name, toString(r.status));
    return;  // the python side counts samples per frame, so a missing one fails the test
  }
  std::printf("%s  {\"frame\": \"%s\", \"id\": %u, \"hex\": \"", first_sample ? "" : ",\n",
              FrameOf<Msg>::spec.name, static_cast<unsigned>(r.frame.id));
  first_sample = false;
  for (std::uint8_t i = 0; i < r.frame.len; ++i) std::printf("%02X", r.frame.data[i]);
  std::printf("\", \"values\": {\"Counter\": %u", counter);
  for (const Expect& e : expect) std::printf(", \"%s\": %.17g", e.signal, e.phys);
  std::printf("}}");
}

void generic(const FrameSpec& spec, std::uint8_t counter, std::initializer_list<Expect> expect) {
  SignalValues v;
  for (const Expect& e : expect) v.v[signalIndex(spec, e.signal)] = e.phys;
  lmpc::hal::CanFrame f;
  const Status st = encodeFrame(spec, v, counter, f);
  if (st != Status::Ok) {
    std::fprintf(stderr, "sample of %s failed to encode: %s\n", spec.name, toString(st));
    return;
  }
  std::printf("%s  {\"frame\": \"%s\", \"id\": %u, \"hex\": \"", first_sample ? "" : ",\n", spec.name,
              static_cast<unsigned>(f.id));
  first_sample = false;
  for (std::uint8_t i = 0; i < f.len; ++i) std::printf("%02X", f.data[i]);
  std::printf("\", \"values\": {\"Counter\": %u", counter);
  for (const Expect& e : expect) std::printf(", \"%s\": %.17g", e.signal, e.phys);
  std::printf("}}");
}

void printSamples() {
  std::printf("\"samples\": [\n");
  sample(GnssPosition{1234.567, -4321.001, FixQuality::RtkFixed}, 0,
         {{"PosX", 1234.567}, {"PosY", -4321.001}, {"FixQuality", 4}});
  sample(GnssPosition{-8388.608, 8388.607, FixQuality::DeadReckoning}, 14,
         {{"PosX", -8388.608}, {"PosY", 8388.607}, {"FixQuality", 5}});
  sample(GnssHeading{-3.14159, 0.0123, HeadingQuality::DualAntennaFixed, 15}, 7,
         {{"Heading", -3.14159}, {"HeadingAccuracy", 0.0123}, {"HeadingQuality", 3}, {"FrameEpoch", 15}});
  sample(GnssHeading{3.1416, 6.5535, HeadingQuality::None, 0}, 1,
         {{"Heading", 3.1416}, {"HeadingAccuracy", 6.5535}, {"HeadingQuality", 0}, {"FrameEpoch", 0}});
  sample(Odometry{13.89, -0.4321, 0.25}, 3, {{"WheelSpeed", 13.89}, {"YawRate", -0.4321}, {"SteerAngle", 0.25}});
  sample(Odometry{-20, 3, -1}, 9, {{"WheelSpeed", -20}, {"YawRate", 3}, {"SteerAngle", -1}});
  sample(SteeringCommand{-0.1234}, 5, {{"SteerAngleCmd", -0.1234}});
  sample(SteeringCommand{1}, 14, {{"SteerAngleCmd", 1}});
  sample(SpeedCommand{8.33}, 2, {{"SpeedCmd", 8.33}});
  sample(SpeedCommand{80}, 0, {{"SpeedCmd", 80}});
  ControllerStatus st;
  st.verdict = Verdict::DeadReckoning;
  st.safe_stop_request = true;
  st.qp_status = QpStatusCode::MaxIterations;
  st.fault_flags = fault::kGnssE2e | fault::kOverrun;
  st.drift_reasons = 0x44;  // position region + dead-reckoning budget
  st.dead_reckoning_s = 1.25;
  st.qp_iterations = 37;
  st.step_time_us = 4711;
  sample(st, 11,
         {{"Verdict", 2}, {"SafeStopRequest", 1}, {"QpStatus", 1}, {"FaultFlags", 0x14}, {"DriftReasons", 0x44},
          {"DeadReckoningTime", 1.25}, {"QpIterations", 37}, {"OdometryImplausible", 0}, {"StepTime", 4711}});
  const ControllerStatus top{Verdict::SafeStop, false, QpStatusCode::NotRun, 63, 255, 12.75, 127, 65535, true};
  sample(top, 12,
         {{"Verdict", 3}, {"SafeStopRequest", 0}, {"QpStatus", 5}, {"FaultFlags", 63}, {"DriftReasons", 255},
          {"DeadReckoningTime", 12.75}, {"QpIterations", 127}, {"OdometryImplausible", 1}, {"StepTime", 65535}});
  sample(Heartbeat{EcuState::Active, 123456789u, 20, 0}, 4,
         {{"EcuState", 2}, {"Uptime", 123456789}, {"ControlPeriod", 20}, {"BusOffCount", 0}});
  sample(Heartbeat{EcuState::Fault, 4294967295u, 255, 255}, 13,
         {{"EcuState", 4}, {"Uptime", 4294967295.0}, {"ControlPeriod", 255}, {"BusOffCount", 255}});
  sample(SilTick{5100u}, 9, {{"SimTime", 5100}});
  sample(SilTick{4294967295u}, 14, {{"SimTime", 4294967295.0}});
  sample(Heartbeat{EcuState::SafeStop, 1000u, 100, 3}, 7,
         {{"EcuState", 3}, {"Uptime", 1000}, {"ControlPeriod", 100}, {"BusOffCount", 3}});
  sample(Heartbeat{EcuState::Released, 5000u, 100, 0}, 2,
         {{"EcuState", 7}, {"Uptime", 5000}, {"ControlPeriod", 100}, {"BusOffCount", 0}});
  sample(VehicleRequest{true, false, true, 13.89}, 6,
         {{"Engage", 1}, {"DriverOverride", 0}, {"ResetSafeStop", 1}, {"SpeedLimit", 13.89}});
  sample(VehicleRequest{false, true, false, 80}, 14,
         {{"Engage", 0}, {"DriverOverride", 1}, {"ResetSafeStop", 0}, {"SpeedLimit", 80}});
  ControllerDiag dg;
  dg.state = EcuState::Ready;
  dg.not_ready_reasons = not_ready::kOffPath | not_ready::kHeading;
  dg.lateral_error_m = -12.345;
  dg.heading_error_rad = 3.142;
  dg.request_rejected = true;
  dg.route_id = 42;
  sample(dg, 8,
         {{"EcuState", 6}, {"NotReadyReasons", 12}, {"LateralError", -12.345}, {"HeadingError", 3.142},
          {"RequestTimeout", 0}, {"RequestRejected", 1}, {"SpeedLimited", 0}, {"RouteId", 42}});
  const ControllerDiag dtop{EcuState::Released, 255, 32.767, -3.142, true, false, true, 255};
  sample(dtop, 0,
         {{"EcuState", 7}, {"NotReadyReasons", 255}, {"LateralError", 32.767}, {"HeadingError", -3.142},
          {"RequestTimeout", 1}, {"RequestRejected", 0}, {"SpeedLimited", 1}, {"RouteId", 255}});
  sample(ModelStatus{-0.01234, true, false}, 3,
         {{"SteerOffset", -0.01234}, {"SteerOffsetIdentified", 1}, {"SteerOffsetAtBound", 0}});
  sample(ModelStatus{0.2, false, true}, 14,
         {{"SteerOffset", 0.2}, {"SteerOffsetIdentified", 0}, {"SteerOffsetAtBound", 1}});
  // The route frames have no message struct: encoded through the table-driven codec by name.
  generic(kRouteHeader, 3, {{"RouteId", 200}, {"Closed", 0}, {"MoreFollows", 1}, {"Continuation", 1},
                            {"SegmentCount", 4095}, {"WindowStart", 7890.3}, {"FrameEpoch", 9}});
  generic(kRouteStart, 4, {{"StartX", -8388.608}, {"StartY", 1234.567}});
  generic(kRouteSegment, 5, {{"SegmentIndex", 17}, {"DeltaX", -32.768}, {"DeltaY", 1.001}, {"Speed", 8.375}});
  generic(kRouteSegment, 14, {{"SegmentIndex", 4095}, {"DeltaX", 32.767}, {"DeltaY", -0.5}, {"Speed", 31.875}});
  generic(kRouteEnd, 6, {{"RouteId", 7}, {"SegmentCount", 120}, {"Checksum", 4023233417.0}});
  generic(kRouteStatus, 9, {{"RouteId", 42}, {"RouteRxState", 3}, {"LastRefusal", 4}, {"Transfers", 43},
                            {"Progress", 8000.4}, {"WindowAhead", 255}, {"NoRoute", 1}});
  std::printf("\n]\n");
}

}  // namespace

int main() {
  std::printf("{\n");
  printFrames();
  printSamples();
  std::printf("}\n");
  return 0;
}
