// The CAN interface as data: one table per frame, mirrored by docs/lmpc.dbc (checked by
// tests/protocol/test_dbc.py). Ids: inputs 0x100.., commands 0x200.., status 0x300...
#pragma once

#include <cstdint>
#include <iterator>

#include "protocol/frame_spec.hpp"

namespace lmpc::protocol {

enum class FixQuality : std::uint8_t { NoFix = 0, Single = 1, Dgnss = 2, RtkFloat = 3, RtkFixed = 4, DeadReckoning = 5 };
enum class HeadingQuality : std::uint8_t { None = 0, CourseOverGround = 1, DualAntennaFloat = 2, DualAntennaFixed = 3 };
enum class Verdict : std::uint8_t { Init = 0, Trusted = 1, DeadReckoning = 2, SafeStop = 3 };
enum class QpStatusCode : std::uint8_t {  // lmpc::QpStatus values, plus NotRun
  Solved = 0, MaxIterations = 1, Infeasible = 2, NumericalFailure = 3, InvalidProblem = 4, NotRun = 5
};
// The lifecycle (docs/integration.md). Standby: not ready to engage (ControllerDiag
// NotReadyReasons says why); Ready: could engage, waits for VehicleRequest.Engage; Active:
// engaged, commands sent; SafeStop: engaged, controlled stop latched; RouteComplete: engaged at
// the end of an open route, stopped there and holding (speed 0); Released: the program stopped
// the car and hands it back before it exits (sent once, last).
enum class EcuState : std::uint8_t {
  Init = 0, Standby = 1, Active = 2, SafeStop = 3, Fault = 4, RouteComplete = 5, Ready = 6, Released = 7,
  Count  // not a state: the number of states, for tables indexed by state (kEcuStateNames)
};

// ControllerDiag.NotReadyReasons bits (8): every reason that keeps the loop from Ready, all
// that apply at once. 0 means Ready (or engaged: the bits are still computed and sent).
namespace not_ready {
inline constexpr std::uint8_t kGnss = 1u << 0;          // no fresh GNSS pose with a usable fix this period
inline constexpr std::uint8_t kOdometry = 1u << 1;      // no odometry accepted this period
inline constexpr std::uint8_t kOffPath = 1u << 2;       // lateral distance to the path above the limit
inline constexpr std::uint8_t kHeading = 1u << 3;       // heading error to the path above the limit
inline constexpr std::uint8_t kNoRequest = 1u << 4;     // VehicleRequest missing or stale
inline constexpr std::uint8_t kOverride = 1u << 5;      // VehicleRequest.DriverOverride = 1
inline constexpr std::uint8_t kSafeStop = 1u << 6;      // a safe stop is latched (ResetSafeStop at standstill)
inline constexpr std::uint8_t kEngageHeld = 1u << 7;    // Engage is 1 since before Ready: send 0 to arm
}  // namespace not_ready

// ControllerStatus.FaultFlags bits (6). QP failures are in QpStatus, the dead-reckoning limit in
// DriftReasons.
namespace fault {
inline constexpr std::uint8_t kGnssTimeout = 1u << 0;
inline constexpr std::uint8_t kOdometryTimeout = 1u << 1;
inline constexpr std::uint8_t kGnssE2e = 1u << 2;      // a GNSS frame was rejected this step
inline constexpr std::uint8_t kOdometryE2e = 1u << 3;  // an odometry frame was rejected this step
inline constexpr std::uint8_t kOverrun = 1u << 4;      // step time above the period (or 65535 us)
inline constexpr std::uint8_t kCommandRejected = 1u << 5;  // encode() or the transmit gate refused a frame
}  // namespace fault
// ControllerStatus.DriftReasons carries bits 0..7 of lmpc::drift_reason (the supervisor's
// SupervisorVerdict::reasons) unchanged; see docs/can.md for the list.

// 3 periods: two consecutive losses are tolerated, the third declares the frame lost. At 100 ms
// that is 300 ms (6 m blind at 20 m/s); openpilot's max(10 periods, 1 s) would be 1 s here.
constexpr std::uint16_t timeoutForPeriodMs(std::uint16_t period_ms) {
  return static_cast<std::uint16_t>(3 * period_ms);
}
inline constexpr std::uint16_t kControlPeriodMs = 100;
inline constexpr std::uint16_t kHeartbeatPeriodMs = 1000;

template <class E>
constexpr std::int32_t enumValue(E e) { return static_cast<std::int32_t>(e); }

inline constexpr ValueName kFixQualityNames[] = {
    {enumValue(FixQuality::NoFix), "NoFix"},       {enumValue(FixQuality::Single), "Single"},
    {enumValue(FixQuality::Dgnss), "Dgnss"},       {enumValue(FixQuality::RtkFloat), "RtkFloat"},
    {enumValue(FixQuality::RtkFixed), "RtkFixed"}, {enumValue(FixQuality::DeadReckoning), "DeadReckoning"}};
inline constexpr ValueName kHeadingQualityNames[] = {
    {enumValue(HeadingQuality::None), "None"},
    {enumValue(HeadingQuality::CourseOverGround), "CourseOverGround"},
    {enumValue(HeadingQuality::DualAntennaFloat), "DualAntennaFloat"},
    {enumValue(HeadingQuality::DualAntennaFixed), "DualAntennaFixed"}};
inline constexpr ValueName kVerdictNames[] = {
    {enumValue(Verdict::Init), "Init"}, {enumValue(Verdict::Trusted), "Trusted"},
    {enumValue(Verdict::DeadReckoning), "DeadReckoning"}, {enumValue(Verdict::SafeStop), "SafeStop"}};
inline constexpr ValueName kQpStatusNames[] = {
    {enumValue(QpStatusCode::Solved), "Solved"},
    {enumValue(QpStatusCode::MaxIterations), "MaxIterations"},
    {enumValue(QpStatusCode::Infeasible), "Infeasible"},
    {enumValue(QpStatusCode::NumericalFailure), "NumericalFailure"},
    {enumValue(QpStatusCode::InvalidProblem), "InvalidProblem"},
    {enumValue(QpStatusCode::NotRun), "NotRun"}};
inline constexpr ValueName kEcuStateNames[] = {
    {enumValue(EcuState::Init), "Init"},         {enumValue(EcuState::Standby), "Standby"},
    {enumValue(EcuState::Active), "Active"},     {enumValue(EcuState::SafeStop), "SafeStop"},
    {enumValue(EcuState::Fault), "Fault"},       {enumValue(EcuState::RouteComplete), "RouteComplete"},
    {enumValue(EcuState::Ready), "Ready"},       {enumValue(EcuState::Released), "Released"}};
inline constexpr ValueName kNoYesNames[] = {{0, "No"}, {1, "Yes"}};
static_assert(std::size(kEcuStateNames) == static_cast<std::size_t>(EcuState::Count),
              "kEcuStateNames is indexed by EcuState: one name per state");

#define LMPC_E2E_SIGNALS                                  \
  {"Crc", 0, 8, false, 1, 0, 0, 255, ""},                 \
  {"Counter", 8, 4, false, 1, 0, 0, kCounterMax, ""}
#define LMPC_ENUM(table) table, static_cast<std::uint8_t>(std::size(table))

// name, start_bit, length, signed, factor, offset, min, max, unit [, values]
inline constexpr SignalSpec kGnssPositionSignals[] = {
    LMPC_E2E_SIGNALS,
    {"FixQuality", 12, 4, false, 1, 0, 0, 5, "", LMPC_ENUM(kFixQualityNames)},
    {"PosX", 16, 24, true, 0.001, 0, -8388.608, 8388.607, "m"},
    {"PosY", 40, 24, true, 0.001, 0, -8388.608, 8388.607, "m"},
};
inline constexpr SignalSpec kGnssHeadingSignals[] = {
    LMPC_E2E_SIGNALS,
    {"HeadingQuality", 12, 4, false, 1, 0, 0, 3, "", LMPC_ENUM(kHeadingQualityNames)},
    {"Heading", 16, 20, true, 0.00001, 0, -3.1416, 3.1416, "rad"},
    {"HeadingAccuracy", 36, 16, false, 0.0001, 0, 0, 6.5535, "rad"},
    {"FrameEpoch", 52, 4, false, 1, 0, 0, 15, ""},  // the local frame of the fix (docs/can.md)
};
inline constexpr SignalSpec kOdometrySignals[] = {
    LMPC_E2E_SIGNALS,
    {"WheelSpeed", 16, 16, true, 0.01, 0, -20, 80, "m/s"},
    {"YawRate", 32, 16, true, 0.0001, 0, -3, 3, "rad/s"},
    {"SteerAngle", 48, 16, true, 0.0001, 0, -1, 1, "rad"},
};
inline constexpr SignalSpec kSteeringCommandSignals[] = {
    LMPC_E2E_SIGNALS,
    {"SteerAngleCmd", 16, 16, true, 0.0001, 0, -1, 1, "rad"},
};
inline constexpr SignalSpec kSpeedCommandSignals[] = {
    LMPC_E2E_SIGNALS,
    {"SpeedCmd", 16, 16, true, 0.01, 0, -20, 80, "m/s"},
};
inline constexpr SignalSpec kControllerStatusSignals[] = {
    LMPC_E2E_SIGNALS,
    {"Verdict", 12, 2, false, 1, 0, 0, 3, "", LMPC_ENUM(kVerdictNames)},
    {"SafeStopRequest", 14, 1, false, 1, 0, 0, 1, "", LMPC_ENUM(kNoYesNames)},
    {"QpStatus", 15, 3, false, 1, 0, 0, 5, "", LMPC_ENUM(kQpStatusNames)},
    {"FaultFlags", 18, 6, false, 1, 0, 0, 63, ""},
    {"DriftReasons", 24, 8, false, 1, 0, 0, 255, ""},
    {"DeadReckoningTime", 32, 8, false, 0.05, 0, 0, 12.75, "s"},
    {"QpIterations", 40, 7, false, 1, 0, 0, 127, ""},
    {"OdometryImplausible", 47, 1, false, 1, 0, 0, 1, "", LMPC_ENUM(kNoYesNames)},
    {"StepTime", 48, 16, false, 1, 0, 0, 65535, "us"},
};
// From the vehicle: the lifecycle requests (docs/integration.md). Engage and ResetSafeStop act
// on their 0 -> 1 edge, DriverOverride as a level; SpeedLimit caps the reference.
inline constexpr SignalSpec kVehicleRequestSignals[] = {
    LMPC_E2E_SIGNALS,
    {"Engage", 12, 1, false, 1, 0, 0, 1, "", LMPC_ENUM(kNoYesNames)},
    {"DriverOverride", 13, 1, false, 1, 0, 0, 1, "", LMPC_ENUM(kNoYesNames)},
    {"ResetSafeStop", 14, 1, false, 1, 0, 0, 1, "", LMPC_ENUM(kNoYesNames)},
    {"SpeedLimit", 16, 16, false, 0.01, 0, 0, 80, "m/s"},
};
// Per step, beside ControllerStatus (which is full): the lifecycle state and why it is not
// Ready, the tracking errors, VehicleRequest supervision and the route id.
inline constexpr SignalSpec kControllerDiagSignals[] = {
    LMPC_E2E_SIGNALS,
    {"EcuState", 12, 4, false, 1, 0, 0, 7, "", LMPC_ENUM(kEcuStateNames)},
    {"NotReadyReasons", 16, 8, false, 1, 0, 0, 255, ""},
    {"LateralError", 24, 16, true, 0.001, 0, -32.768, 32.767, "m"},
    {"HeadingError", 40, 13, true, 0.001, 0, -3.142, 3.142, "rad"},
    {"RequestTimeout", 53, 1, false, 1, 0, 0, 1, "", LMPC_ENUM(kNoYesNames)},
    {"RequestRejected", 54, 1, false, 1, 0, 0, 1, "", LMPC_ENUM(kNoYesNames)},
    {"SpeedLimited", 55, 1, false, 1, 0, 0, 1, "", LMPC_ENUM(kNoYesNames)},
    {"RouteId", 56, 8, false, 1, 0, 0, 255, ""},
};
// Route transfer from the planner (docs/can.md, "Route transfer"): RouteHeader, RouteStart,
// SegmentCount RouteSegment frames (one point each, SegmentIndex 0, 1, ...), RouteEnd with a
// CRC-32 over the whole route. Points are the previous point plus (DeltaX, DeltaY) in mm, the
// first one relative to RouteStart; coordinates are those of the GNSS frames' local frame.
inline constexpr ValueName kRouteRxStateNames[] = {{0, "Idle"}, {1, "Receiving"}, {2, "Accepted"}, {3, "Refused"}};
inline constexpr ValueName kRouteRefusalNames[] = {
    {0, "None"},       {1, "BadE2e"},       {2, "OutOfOrder"}, {3, "WrongCount"}, {4, "Checksum"},
    {5, "Conditioning"}, {6, "TooLong"},    {7, "Timeout"},    {8, "NotContinuation"}};
inline constexpr SignalSpec kRouteHeaderSignals[] = {
    LMPC_E2E_SIGNALS,
    {"RouteId", 12, 8, false, 1, 0, 0, 255, ""},
    {"Closed", 20, 1, false, 1, 0, 0, 1, "", LMPC_ENUM(kNoYesNames)},
    {"MoreFollows", 21, 1, false, 1, 0, 0, 1, "", LMPC_ENUM(kNoYesNames)},
    {"Continuation", 22, 1, false, 1, 0, 0, 1, "", LMPC_ENUM(kNoYesNames)},
    {"SegmentCount", 24, 12, false, 1, 0, 1, 4095, ""},
    {"WindowStart", 36, 24, false, 0.1, 0, 0, 1677721.5, "m"},
    {"FrameEpoch", 60, 4, false, 1, 0, 0, 15, ""},  // the local frame of the points (docs/can.md)
};
inline constexpr SignalSpec kRouteStartSignals[] = {
    LMPC_E2E_SIGNALS,
    {"StartX", 16, 24, true, 0.001, 0, -8388.608, 8388.607, "m"},
    {"StartY", 40, 24, true, 0.001, 0, -8388.608, 8388.607, "m"},
};
inline constexpr SignalSpec kRouteSegmentSignals[] = {
    LMPC_E2E_SIGNALS,
    {"SegmentIndex", 12, 12, false, 1, 0, 0, 4095, ""},
    {"DeltaX", 24, 16, true, 0.001, 0, -32.768, 32.767, "m"},
    {"DeltaY", 40, 16, true, 0.001, 0, -32.768, 32.767, "m"},
    {"Speed", 56, 8, false, 0.125, 0, 0, 31.875, "m/s"},
};
inline constexpr SignalSpec kRouteEndSignals[] = {
    LMPC_E2E_SIGNALS,
    {"RouteId", 12, 8, false, 1, 0, 0, 255, ""},
    {"SegmentCount", 20, 12, false, 1, 0, 0, 4095, ""},
    {"Checksum", 32, 32, false, 1, 0, 0, 4294967295.0, ""},
};
// Per step: the route in force, the receiver's state and its last refusal, the car's progress.
inline constexpr SignalSpec kRouteStatusSignals[] = {
    LMPC_E2E_SIGNALS,
    {"RouteId", 12, 8, false, 1, 0, 0, 255, ""},
    {"RouteRxState", 20, 2, false, 1, 0, 0, 3, "", LMPC_ENUM(kRouteRxStateNames)},
    {"LastRefusal", 22, 4, false, 1, 0, 0, 8, "", LMPC_ENUM(kRouteRefusalNames)},
    {"Transfers", 26, 6, false, 1, 0, 0, 63, ""},
    {"Progress", 32, 23, false, 0.1, 0, 0, 838860.7, "m"},
    {"WindowAhead", 56, 8, false, 1, 0, 0, 255, "m"},
    {"NoRoute", 55, 1, false, 1, 0, 0, 1, ""},  // no route in force yet (lmpc-ecu without --path)
};
// Per step: the model the controller identified online that an integrator keeps across drives
// (docs/can.md, "ModelStatus"): the road wheels' steering offset against the angle sensor
// (actual = measured + SteerOffset), whether enough samples stand behind it, and whether it sits
// at its bound (a sensor or the car needs a workshop).
inline constexpr SignalSpec kModelStatusSignals[] = {
    LMPC_E2E_SIGNALS,
    {"SteerOffset", 16, 16, true, 0.00001, 0, -0.2, 0.2, "rad"},
    {"SteerOffsetIdentified", 32, 1, false, 1, 0, 0, 1, "", LMPC_ENUM(kNoYesNames)},
    {"SteerOffsetAtBound", 33, 1, false, 1, 0, 0, 1, "", LMPC_ENUM(kNoYesNames)},
};
// SIL only: the harness's clock in lockstep runs (lmpc-ecu --lockstep steps on it).
inline constexpr SignalSpec kSilTickSignals[] = {
    LMPC_E2E_SIGNALS,
    {"SimTime", 16, 32, false, 1, 0, 0, 4294967295.0, "ms"},
};
inline constexpr SignalSpec kHeartbeatSignals[] = {
    LMPC_E2E_SIGNALS,
    {"EcuState", 12, 4, false, 1, 0, 0, 7, "", LMPC_ENUM(kEcuStateNames)},
    {"Uptime", 16, 32, false, 1, 0, 0, 4294967295.0, "ms"},
    {"ControlPeriod", 48, 8, false, 1, 0, 1, 255, "ms"},
    {"BusOffCount", 56, 8, false, 1, 0, 0, 255, ""},
};

#undef LMPC_E2E_SIGNALS
#undef LMPC_ENUM
#define LMPC_SIGNALS(table) table, static_cast<std::uint8_t>(std::size(table))

// name, id, dlc, period_ms, timeout_ms, data_id, sender, signals
inline constexpr FrameSpec kGnssPosition{
    "GNSS_Position", 0x100, 8, kControlPeriodMs, timeoutForPeriodMs(kControlPeriodMs), 0x4C10, "GNSS", LMPC_SIGNALS(kGnssPositionSignals)};
inline constexpr FrameSpec kGnssHeading{
    "GNSS_Heading", 0x101, 8, kControlPeriodMs, timeoutForPeriodMs(kControlPeriodMs), 0x4C11, "GNSS", LMPC_SIGNALS(kGnssHeadingSignals)};
inline constexpr FrameSpec kOdometry{
    "Odometry", 0x102, 8, kControlPeriodMs, timeoutForPeriodMs(kControlPeriodMs), 0x4C12, "VEHICLE", LMPC_SIGNALS(kOdometrySignals)};
inline constexpr FrameSpec kVehicleRequest{
    "VehicleRequest", 0x103, 8, kControlPeriodMs, timeoutForPeriodMs(kControlPeriodMs), 0x4C13, "VEHICLE", LMPC_SIGNALS(kVehicleRequestSignals)};
inline constexpr FrameSpec kSteeringCommand{
    "SteeringCommand", 0x200, 8, kControlPeriodMs, timeoutForPeriodMs(kControlPeriodMs), 0x4C20, "LMPC", LMPC_SIGNALS(kSteeringCommandSignals)};
inline constexpr FrameSpec kSpeedCommand{
    "SpeedCommand", 0x201, 8, kControlPeriodMs, timeoutForPeriodMs(kControlPeriodMs), 0x4C21, "LMPC", LMPC_SIGNALS(kSpeedCommandSignals)};
inline constexpr FrameSpec kControllerStatus{
    "ControllerStatus", 0x300, 8, kControlPeriodMs, timeoutForPeriodMs(kControlPeriodMs), 0x4C30, "LMPC", LMPC_SIGNALS(kControllerStatusSignals)};
inline constexpr FrameSpec kControllerDiag{
    "ControllerDiag", 0x302, 8, kControlPeriodMs, timeoutForPeriodMs(kControlPeriodMs), 0x4C32, "LMPC", LMPC_SIGNALS(kControllerDiagSignals)};
inline constexpr FrameSpec kSilTick{
    "SilTick", 0x1F0, 8, kControlPeriodMs, timeoutForPeriodMs(kControlPeriodMs), 0x4C1F, "SIL", LMPC_SIGNALS(kSilTickSignals)};
// The route frames come in bursts, not periodically: period_ms is the longest gap allowed inside
// a transfer before it is refused (Timeout), timeout_ms the same plus a period.
inline constexpr std::uint16_t kRouteFrameGapMs = 500;
inline constexpr FrameSpec kRouteHeader{
    "RouteHeader", 0x110, 8, kRouteFrameGapMs, kRouteFrameGapMs + kControlPeriodMs, 0x4C40, "PLANNER", LMPC_SIGNALS(kRouteHeaderSignals)};
inline constexpr FrameSpec kRouteStart{
    "RouteStart", 0x111, 8, kRouteFrameGapMs, kRouteFrameGapMs + kControlPeriodMs, 0x4C41, "PLANNER", LMPC_SIGNALS(kRouteStartSignals)};
inline constexpr FrameSpec kRouteSegment{
    "RouteSegment", 0x112, 8, kRouteFrameGapMs, kRouteFrameGapMs + kControlPeriodMs, 0x4C42, "PLANNER", LMPC_SIGNALS(kRouteSegmentSignals)};
inline constexpr FrameSpec kRouteEnd{
    "RouteEnd", 0x113, 8, kRouteFrameGapMs, kRouteFrameGapMs + kControlPeriodMs, 0x4C43, "PLANNER", LMPC_SIGNALS(kRouteEndSignals)};
inline constexpr FrameSpec kRouteStatus{
    "RouteStatus", 0x303, 8, kControlPeriodMs, timeoutForPeriodMs(kControlPeriodMs), 0x4C33, "LMPC", LMPC_SIGNALS(kRouteStatusSignals)};
inline constexpr FrameSpec kModelStatus{
    "ModelStatus", 0x304, 8, kControlPeriodMs, timeoutForPeriodMs(kControlPeriodMs), 0x4C34, "LMPC", LMPC_SIGNALS(kModelStatusSignals)};
inline constexpr FrameSpec kHeartbeat{
    "Heartbeat", 0x301, 8, kHeartbeatPeriodMs, timeoutForPeriodMs(kHeartbeatPeriodMs), 0x4C31, "LMPC",
    LMPC_SIGNALS(kHeartbeatSignals)};

#undef LMPC_SIGNALS

inline constexpr const FrameSpec* kFrames[] = {&kGnssPosition,    &kGnssHeading,  &kOdometry,
                                               &kSteeringCommand, &kSpeedCommand, &kControllerStatus,
                                               &kHeartbeat,      &kSilTick,      &kVehicleRequest,
                                               &kControllerDiag,  &kRouteHeader,  &kRouteStart,
                                               &kRouteSegment,    &kRouteEnd,     &kRouteStatus,
                                               &kModelStatus};

constexpr bool framesDistinct() {
  for (std::size_t i = 0; i < std::size(kFrames); ++i)
    for (std::size_t j = i + 1; j < std::size(kFrames); ++j)
      if (kFrames[i]->id == kFrames[j]->id || kFrames[i]->data_id == kFrames[j]->data_id) return false;
  return true;
}
static_assert(isValidFrame(kGnssPosition));
static_assert(isValidFrame(kGnssHeading));
static_assert(isValidFrame(kOdometry));
static_assert(isValidFrame(kSteeringCommand));
static_assert(isValidFrame(kSpeedCommand));
static_assert(isValidFrame(kControllerStatus));
static_assert(isValidFrame(kHeartbeat));
static_assert(isValidFrame(kSilTick));
static_assert(isValidFrame(kVehicleRequest));
static_assert(isValidFrame(kControllerDiag));
static_assert(isValidFrame(kRouteHeader));
static_assert(isValidFrame(kRouteStart));
static_assert(isValidFrame(kRouteSegment));
static_assert(isValidFrame(kRouteEnd));
static_assert(isValidFrame(kRouteStatus));
static_assert(isValidFrame(kModelStatus));
static_assert(framesDistinct(), "CAN ids and E2E data IDs must be unique");

}  // namespace lmpc::protocol
