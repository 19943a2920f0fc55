// One counter per rejection class and per loop fault, all saturating. Reported in the
// ControllerStatus frame as flags of the current step and readable in full via a getter.
#pragma once

#include <cstdint>

namespace lmpc::app {

struct FaultCounters {
  // Receive path (all input frames together; per-frame counts are in the E2eReceivers).
  std::uint32_t unknown_id = 0;        // a frame whose id is not an input of the loop
  std::uint32_t wrong_length = 0;
  std::uint32_t bad_crc = 0;
  std::uint32_t counter_repeated = 0;
  std::uint32_t counter_jump = 0;
  std::uint32_t out_of_range = 0;
  std::uint32_t gnss_no_fix = 0;       // valid frame, but FixQuality/HeadingQuality unusable
  std::uint32_t gnss_timeouts = 0;     // outages of GNSS_Position or GNSS_Heading, once each
  std::uint32_t odometry_timeouts = 0; // outages of Odometry, once each
  std::uint32_t gnss_missing_steps = 0;  // steps run without a fresh GNSS pose where one was due (dead reckoned)
  std::uint32_t gnss_between_steps = 0;  // steps between two fixes of a slower GNSS (predicted, not drift)
  std::uint32_t gnss_unpaired = 0;       // a GNSS_Position or GNSS_Heading dropped without its partner
  std::uint32_t gnss_too_old = 0;        // a complete fix older than its max age at the step: not used
  std::uint32_t stamp_behind = 0;        // a receive stamp behind the input's previous one: raised to it
  std::uint32_t stamp_future = 0;        // a receive stamp after the step's time: pulled back to it
  // Controller.
  std::uint32_t qp_not_solved = 0;     // QpStatus other than Solved
  std::uint32_t qp_fallbacks = 0;      // QP result unusable: shifted previous plan applied
  std::uint32_t projections = 0;       // MPC first move clamped into its bounds
  // Odometry channels found implausible (lmpc::OdometryMonitor), once per engagement each.
  std::uint32_t wheel_speed_implausible = 0;
  std::uint32_t yaw_rate_implausible = 0;
  std::uint32_t steer_angle_implausible = 0;
  // Safety layer and loop.
  std::uint32_t non_finite_commands = 0;  // NaN/Inf from the controller: last safe value held
  std::uint32_t limit_clamps = 0;         // a finite command moved into the safety envelope
  std::uint32_t command_rejected = 0;     // the codec refused to encode an output
  std::uint32_t tx_failed = 0;            // CanBus::send() returned an error
  std::uint32_t tx_refused = 0;           // the transmit gate refused a frame (not sent)
  std::uint32_t bus_off = 0;              // CAN bus-off events (from the HAL's counters)
  std::uint32_t overruns = 0;             // step time above the budget
  std::uint32_t time_backward = 0;        // now_us below the previous step's
  std::uint32_t time_forward_jump = 0;    // now_us more than max_step_gap_us after the previous
  std::uint32_t safe_stops = 0;           // times the safe stop latched
  // Lifecycle (VehicleRequest, docs/integration.md).
  std::uint32_t request_timeouts = 0;     // VehicleRequest went stale while supervised, once per outage
  std::uint32_t engage_refused = 0;       // an Engage edge while not Ready
  std::uint32_t disengages = 0;           // engaged -> Engage = 0
  std::uint32_t driver_overrides = 0;     // engaged -> DriverOverride = 1
  std::uint32_t reset_refused = 0;        // a ResetSafeStop edge while moving (or without odometry)
  std::uint32_t safe_stop_resets = 0;     // latched safe stops cleared by ResetSafeStop
  // Restarts after a safe stop (docs/supervisor.md "Restart").
  std::uint32_t restarts_carried = 0;     // engaged from the pose carried through the stop (fix judged, not taken)
  std::uint32_t restart_fixes_refused = 0;  // steps after such a restart with the fix not accepted yet
  // Route transfer (route_receiver.hpp)
  std::uint32_t routes_accepted = 0;  // route transfers accepted (conditioned and handed to the loop)
  std::uint32_t route_refused_e2e = 0;  // route transfers refused: a frame failed its CRC, length or range checks
  std::uint32_t route_refused_order = 0;  // route transfers refused: a frame out of sequence
  std::uint32_t route_refused_count = 0;  // route transfers refused: segments received differ from SegmentCount
  std::uint32_t route_refused_checksum = 0;  // route transfers refused: CRC-32 over the route mismatched
  std::uint32_t route_refused_conditioning = 0;  // route transfers refused by the route conditioner
  std::uint32_t route_refused_too_long = 0;  // route transfers refused: more segments than the buffer, or a lap as windows
  std::uint32_t route_refused_timeout = 0;  // route transfers refused: no frame for kRouteFrameGapMs mid-transfer
  std::uint32_t route_refused_continuation = 0;  // route transfers refused: a window of a route not in force
  std::uint32_t route_duplicates = 0;  // a RouteSegment repeated with the same index and content: ignored
  std::uint32_t route_frames_ignored = 0;  // route frames outside a transfer (or after its refusal): ignored
  // Frame epochs (docs/can.md, "Frame epochs"; ControlLoop::pairFrame)
  std::uint32_t frame_reanchors = 0;  // a fix of a newer GNSS frame epoch: the frames' offset measured
  std::uint32_t frame_moves = 0;  // a route of the newer epoch adopted: the loop's state moved into its frame
  std::uint32_t frame_epoch_unpaired = 0;  // fixes of an epoch with no known offset to the route's: not used
};

// Every counter by name, in declaration order (logs, the SIL's JSON).
struct FaultCounterField {
  const char* name;
  std::uint32_t FaultCounters::*member;
};
inline constexpr FaultCounterField kFaultCounterFields[] = {
    {"unknown_id", &FaultCounters::unknown_id},
    {"wrong_length", &FaultCounters::wrong_length},
    {"bad_crc", &FaultCounters::bad_crc},
    {"counter_repeated", &FaultCounters::counter_repeated},
    {"counter_jump", &FaultCounters::counter_jump},
    {"out_of_range", &FaultCounters::out_of_range},
    {"gnss_no_fix", &FaultCounters::gnss_no_fix},
    {"gnss_timeouts", &FaultCounters::gnss_timeouts},
    {"odometry_timeouts", &FaultCounters::odometry_timeouts},
    {"gnss_missing_steps", &FaultCounters::gnss_missing_steps},
    {"gnss_between_steps", &FaultCounters::gnss_between_steps},
    {"gnss_unpaired", &FaultCounters::gnss_unpaired},
    {"gnss_too_old", &FaultCounters::gnss_too_old},
    {"stamp_behind", &FaultCounters::stamp_behind},
    {"stamp_future", &FaultCounters::stamp_future},
    {"qp_not_solved", &FaultCounters::qp_not_solved},
    {"qp_fallbacks", &FaultCounters::qp_fallbacks},
    {"projections", &FaultCounters::projections},
    {"wheel_speed_implausible", &FaultCounters::wheel_speed_implausible},
    {"yaw_rate_implausible", &FaultCounters::yaw_rate_implausible},
    {"steer_angle_implausible", &FaultCounters::steer_angle_implausible},
    {"non_finite_commands", &FaultCounters::non_finite_commands},
    {"limit_clamps", &FaultCounters::limit_clamps},
    {"command_rejected", &FaultCounters::command_rejected},
    {"tx_failed", &FaultCounters::tx_failed},
    {"tx_refused", &FaultCounters::tx_refused},
    {"overruns", &FaultCounters::overruns},
    {"time_backward", &FaultCounters::time_backward},
    {"time_forward_jump", &FaultCounters::time_forward_jump},
    {"safe_stops", &FaultCounters::safe_stops},
    {"bus_off", &FaultCounters::bus_off},
    {"request_timeouts", &FaultCounters::request_timeouts},
    {"engage_refused", &FaultCounters::engage_refused},
    {"disengages", &FaultCounters::disengages},
    {"driver_overrides", &FaultCounters::driver_overrides},
    {"reset_refused", &FaultCounters::reset_refused},
    {"safe_stop_resets", &FaultCounters::safe_stop_resets},
    {"restarts_carried", &FaultCounters::restarts_carried},
    {"restart_fixes_refused", &FaultCounters::restart_fixes_refused},
    {"routes_accepted", &FaultCounters::routes_accepted},
    {"route_refused_e2e", &FaultCounters::route_refused_e2e},
    {"route_refused_order", &FaultCounters::route_refused_order},
    {"route_refused_count", &FaultCounters::route_refused_count},
    {"route_refused_checksum", &FaultCounters::route_refused_checksum},
    {"route_refused_conditioning", &FaultCounters::route_refused_conditioning},
    {"route_refused_too_long", &FaultCounters::route_refused_too_long},
    {"route_refused_timeout", &FaultCounters::route_refused_timeout},
    {"route_refused_continuation", &FaultCounters::route_refused_continuation},
    {"route_duplicates", &FaultCounters::route_duplicates},
    {"route_frames_ignored", &FaultCounters::route_frames_ignored},
    {"frame_reanchors", &FaultCounters::frame_reanchors},
    {"frame_moves", &FaultCounters::frame_moves},
    {"frame_epoch_unpaired", &FaultCounters::frame_epoch_unpaired},
};
static_assert(sizeof(FaultCounters) == sizeof(kFaultCounterFields) / sizeof(kFaultCounterFields[0]) * sizeof(std::uint32_t),
              "every counter has its name");

inline void bump(std::uint32_t& c) {
  if (c != UINT32_MAX) ++c;
}

}  // namespace lmpc::app
