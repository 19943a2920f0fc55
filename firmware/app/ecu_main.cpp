// lmpc-ecu: the ECU program on Linux. Constructs the SocketCAN bus and the CLOCK_MONOTONIC
// clock, loads the path, and runs the ControlLoop either periodically (absolute deadlines) or in
// lockstep with a SIL harness that is the time master. See docs/app.md.
#include <sched.h>
#include <signal.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

#include "app/bus_io.hpp"
#include "app/control_loop.hpp"
#include "app/ecu_report.hpp"
#include "app/route_file.hpp"
#include "app/route_io.hpp"
#include "app/route_summary.hpp"
#include "app/sil_lockstep.hpp"
#include "control/route_conditioning.hpp"
#include "hal/linux/linux_clock.hpp"
#include "hal/socketcan/socketcan_bus.hpp"

namespace {

using namespace lmpc;

using EcuPath = ReferencePath<app::kRouteCapacity>;
using EcuConditioner = RouteConditioner<app::kRouteCapacity>;
// Routes from the planner over CAN (docs/can.md, "Route transfer"): up to 4095 points a
// transfer, conditioned into one of two more EcuPath buffers.
using EcuRouteReceiver = app::RouteReceiver<EcuPath, 4095>;
// Frames read per period: a route transfer arrives in bursts beside the inputs.
constexpr std::size_t kMaxFramesPerPeriod = 256;

// Exit codes (docs/integration.md). kExitOk: stopped by a signal at a standstill (or never
// engaged), Released sent. kExitNoStandstill: stopped by a signal with the speed command at 0, but
// no measured standstill within the hold time (or a second signal cut the wait short), Released
// sent.
enum Exit : int {
  kExitOk = 0, kExitUsage = 2, kExitPath = 3, kExitCan = 4, kExitRuntime = 5, kExitNoStandstill = 6
};

// After the stop ramp, how long the program waits for the car to report a standstill.
constexpr double kStandstillHold_s = 3.0;

struct Options {
  const char* ifname = nullptr;
  const char* path = nullptr;
  bool rt = false;
  bool lockstep = false;
  app::ControllerMode controller = app::ControllerMode::Lmpc;
  double speed_kmh = 30;
  int period_ms = 100;
  double reference_point_m = static_cast<double>(app::kDefaultReferencePoint_m);
  bool check = false;  // load and condition the route, print its summary, exit
  const char* report = nullptr;  // --report PATH: the machine-readable record (app/ecu_report.hpp)
  ClosedMode closed = ClosedMode::Auto;
  SpeedProfile profile = SpeedProfile::Constant;
  double lat_accel_max_mps2 = 4;
  double accel_max_mps2 = 0.5, decel_max_mps2 = 0.5;
  // Lifecycle (docs/integration.md).
  bool auto_engage = false;
  double ready_distance_m = 1.0;
  double ready_heading_deg = 15.0;
  int route_id = 0;
  int frame_epoch = 0;  // GNSS frame epoch of the --path route (docs/can.md, "Frame epochs")
  // Vehicle parameters (NaN: the controller's own default).
  double wheelbase_m = std::nan("");
  double delay_compensation_s = std::nan("");
  double steer_max_deg = std::nan("");
  double steer_offset_rad = std::nan("");  // a stored steering offset (NaN: none)
};

// A number option in [lo, hi]; false (and a message) otherwise.
bool numberOption(const char* name, const char* text, double lo, double hi, const char* unit, double& out) {
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (end == text || *end != '\0' || !(v >= lo && v <= hi)) {
    std::fprintf(stderr, "lmpc-ecu: %s: not a number in [%g, %g] %s: '%s'\n", name, lo, hi, unit, text);
    return false;
  }
  out = v;
  return true;
}

// An integer option in [lo, hi]; false (and a message) otherwise.
bool integerOption(const char* name, const char* text, int lo, int hi, int& out) {
  double v = 0;
  if (!numberOption(name, text, lo, hi, "", v)) return false;
  if (v != std::floor(v)) {
    std::fprintf(stderr, "lmpc-ecu: %s: an integer %d..%d, not '%s'\n", name, lo, hi, text);
    return false;
  }
  out = static_cast<int>(v);
  return true;
}

void usage() {
  std::fprintf(stderr,
               "usage: lmpc-ecu --can IFNAME [--path FILE.csv] [--rt] [--lockstep] [--speed-kmh V] "
               "[--period-ms 100|20] [--controller lmpc|lmpc-paper|mpc] [--reference-point-m M]\n"
               "                [--closed auto|yes|no] [--speed-profile const|curvature|file] [--lat-accel-max A]\n"
               "                [--accel-max A] [--decel-max A]\n"
               "                [--auto-engage] [--ready-distance-m D] [--ready-heading-deg H] [--route-id N]\n"
               "                [--frame-epoch E]\n"
               "                [--wheelbase-m L] [--delay-compensation-s T] [--steer-max-deg D] [--steer-offset-rad O]\n"
               "       lmpc-ecu --path FILE.csv --check [route options]: load and condition the route, print\n"
               "                a one-line summary, exit 0 (accepted) or 2 (refused); no bus is opened\n"
               "  --path: the start-up route; without it the ECU waits in Standby (NotReadyReasons bit 2,\n"
               "                RouteStatus.NoRoute 1) for a route sent over CAN (tools/send-route)\n"
               "  --speed-kmh: cruise speed, 0..108 (default 30); the route's speed profile stays under it\n"
               "  --closed: a lap (auto: the last point within 1.5 spacings of the first)\n"
               "  --speed-profile: const (default), curvature (v <= sqrt(lat-accel-max / |kappa|), default\n"
               "                4 m/s^2), file (the route's speed column); open routes end at a standstill\n"
               "  --accel-max 0.01..0.5, --decel-max 0.01..2 m/s^2 (default 0.5 each; the safety table's\n"
               "                limits): the profile's and the MPC's speed increment bounds\n"
               "  --controller: lmpc (default) is the product; lmpc-paper and mpc are the paper's methods,\n"
               "                for comparison runs (tools/sil --bus)\n"
               "  --reference-point-m: GNSS antenna (the point kept on the path) ahead of the rear axle,\n"
               "                in m, 0..10 (default 1.585: over the CG); every controller\n"
               "  --auto-engage: engage by itself with the first fresh inputs, no VehicleRequest needed and no\n"
               "                path check (SIL and benches only; the product waits for Engage while Ready)\n"
               "  --ready-distance-m 0.1..10 (default 1), --ready-heading-deg 1..90 (default 15): how close to\n"
               "                the path, in place and heading, the car must be to be Ready\n"
               "  --route-id 0..255 (default 0): reported in ControllerDiag\n"
               "  --report PATH: one key=value line per event (ready, stop, exit: counters, safe-stop\n"
               "                cause) for programs; stderr is for people (docs/app.md)\n"
               "  --frame-epoch 0..15 (default 0): the GNSS_Heading.FrameEpoch the --path route is in\n"
               "  --wheelbase-m 1..6 (default 2.6), --delay-compensation-s 0..0.3 (default 0.05 for lmpc, 0\n"
               "                for the paper's methods), --steer-max-deg 5..25 (default 25): the vehicle\n"
               "                the controller assumes, inside the safety table (docs/integration.md)\n"
               "  --steer-offset-rad O: the road wheels' offset against the angle sensor identified in an\n"
               "                earlier drive (ModelStatus.SteerOffset, or the exit line), the start of this\n"
               "                drive's identification; inside +-adaptation.steer_offset_max_rad (0.05)\n"
               "  exit codes: 0 stopped at a standstill, 2 usage, 3 path file, 4 CAN interface, 5 CAN at run\n"
               "                time, 6 stopped with the speed command at 0 but no standstill measured\n");
}

bool parseArgs(int argc, char** argv, Options& o) {
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    const bool has_value = i + 1 < argc;
    if (std::strcmp(a, "--can") == 0 && has_value) o.ifname = argv[++i];
    else if (std::strcmp(a, "--path") == 0 && has_value) o.path = argv[++i];
    else if (std::strcmp(a, "--rt") == 0) o.rt = true;
    else if (std::strcmp(a, "--check") == 0) o.check = true;
    else if (std::strcmp(a, "--closed") == 0 && has_value) {
      const char* v = argv[++i];
      if (std::strcmp(v, "auto") == 0) o.closed = ClosedMode::Auto;
      else if (std::strcmp(v, "yes") == 0) o.closed = ClosedMode::Closed;
      else if (std::strcmp(v, "no") == 0) o.closed = ClosedMode::Open;
      else {
        std::fprintf(stderr, "lmpc-ecu: --closed: expected auto, yes or no, not '%s'\n", v);
        return false;
      }
    } else if (std::strcmp(a, "--speed-profile") == 0 && has_value) {
      const char* v = argv[++i];
      if (std::strcmp(v, "const") == 0) o.profile = SpeedProfile::Constant;
      else if (std::strcmp(v, "curvature") == 0) o.profile = SpeedProfile::Curvature;
      else if (std::strcmp(v, "file") == 0) o.profile = SpeedProfile::File;
      else {
        std::fprintf(stderr, "lmpc-ecu: --speed-profile: expected const, curvature or file, not '%s'\n", v);
        return false;
      }
    } else if ((std::strcmp(a, "--lat-accel-max") == 0 || std::strcmp(a, "--accel-max") == 0 ||
                std::strcmp(a, "--decel-max") == 0) && has_value) {
      const bool lat = std::strcmp(a, "--lat-accel-max") == 0, acc = std::strcmp(a, "--accel-max") == 0;
      const double hi = lat ? 20.0 : static_cast<double>(acc ? app::kDefaultSafetyLimits.accel_max_mps2
                                                               : app::kDefaultSafetyLimits.decel_max_mps2);
      const double lo = lat ? 0.1 : 0.01;
      char* end = nullptr;
      const double v = std::strtod(argv[++i], &end);
      if (*end != '\0' || !(v >= lo && v <= hi)) {
        std::fprintf(stderr, "lmpc-ecu: %s: not a number in [%g, %g] m/s^2: '%s'\n", a, lo, hi, argv[i]);
        return false;
      }
      (lat ? o.lat_accel_max_mps2 : (acc ? o.accel_max_mps2 : o.decel_max_mps2)) = v;
    }
    else if (std::strcmp(a, "--lockstep") == 0) o.lockstep = true;
    else if (std::strcmp(a, "--report") == 0 && has_value) o.report = argv[++i];
    else if (std::strcmp(a, "--auto-engage") == 0) o.auto_engage = true;
    else if (std::strcmp(a, "--ready-distance-m") == 0 && has_value) {
      if (!numberOption(a, argv[++i], 0.1, static_cast<double>(app::kMaxReadyDistance_m), "m", o.ready_distance_m)) return false;
    } else if (std::strcmp(a, "--ready-heading-deg") == 0 && has_value) {
      if (!numberOption(a, argv[++i], 1, 90, "deg", o.ready_heading_deg)) return false;
    } else if (std::strcmp(a, "--route-id") == 0 && has_value) {
      if (!integerOption(a, argv[++i], 0, 255, o.route_id)) return false;
    } else if (std::strcmp(a, "--frame-epoch") == 0 && has_value) {
      if (!integerOption(a, argv[++i], 0, 15, o.frame_epoch)) return false;
    } else if (std::strcmp(a, "--wheelbase-m") == 0 && has_value) {
      if (!numberOption(a, argv[++i], 1, 6, "m", o.wheelbase_m)) return false;
    } else if (std::strcmp(a, "--delay-compensation-s") == 0 && has_value) {
      if (!numberOption(a, argv[++i], 0, 0.3, "s", o.delay_compensation_s)) return false;
    } else if (std::strcmp(a, "--steer-max-deg") == 0 && has_value) {
      if (!numberOption(a, argv[++i], 5, 25, "deg", o.steer_max_deg)) return false;
    } else if (std::strcmp(a, "--steer-offset-rad") == 0 && has_value) {
      // Any number here; the parameter table and its rule (adaptation.steer_offset_stored_rad)
      // refuse one outside the offset's bound at start-up, as every other parameter.
      if (!numberOption(a, argv[++i], -1e6, 1e6, "rad", o.steer_offset_rad)) return false;
    }
    else if (std::strcmp(a, "--controller") == 0 && has_value) {
      const char* v = argv[++i];
      if (std::strcmp(v, "lmpc") == 0) o.controller = app::ControllerMode::Lmpc;
      else if (std::strcmp(v, "lmpc-paper") == 0) o.controller = app::ControllerMode::LmpcPaper;
      else if (std::strcmp(v, "mpc") == 0) o.controller = app::ControllerMode::Mpc;
      else {
        std::fprintf(stderr, "lmpc-ecu: --controller: expected lmpc, lmpc-paper or mpc, not '%s'\n", v);
        return false;
      }
    }
    else if (std::strcmp(a, "--speed-kmh") == 0 && has_value) {
      char* end = nullptr;
      o.speed_kmh = std::strtod(argv[++i], &end);
      if (*end != '\0' || !(o.speed_kmh >= 0 && o.speed_kmh <= 108)) {
        std::fprintf(stderr, "lmpc-ecu: --speed-kmh: not a number in [0, 108]: '%s'\n", argv[i]);
        return false;
      }
    } else if (std::strcmp(a, "--reference-point-m") == 0 && has_value) {
      char* end = nullptr;
      o.reference_point_m = std::strtod(argv[++i], &end);
      if (*end != '\0' || !(o.reference_point_m >= 0 && o.reference_point_m <= app::kMaxReferencePoint_m)) {
        std::fprintf(stderr, "lmpc-ecu: --reference-point-m: not a number in [0, %.0f] m: '%s'\n",
                     static_cast<double>(app::kMaxReferencePoint_m), argv[i]);
        return false;
      }
    } else if (std::strcmp(a, "--period-ms") == 0 && has_value) {
      o.period_ms = std::atoi(argv[++i]);
      if (o.period_ms != 100 && o.period_ms != 20) {
        std::fprintf(stderr, "lmpc-ecu: --period-ms: must be 100 or 20 (the compiled variants)\n");
        return false;
      }
    } else if (std::strcmp(a, "--help") == 0 || std::strcmp(a, "-h") == 0) {
      return false;
    } else {
      std::fprintf(stderr, "lmpc-ecu: unknown or incomplete argument '%s'\n", a);
      return false;
    }
  }
  if ((o.check && o.path == nullptr) || (o.ifname == nullptr && !o.check)) {
    std::fprintf(stderr, "lmpc-ecu: --can is required (--check: --path)\n");
    return false;
  }
  return true;
}

// SCHED_FIFO and locked memory; each failure is reported and the program continues without it.
void enterRealtime() {
  sched_param sp{};
  sp.sched_priority = 80;
  if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
    std::fprintf(stderr, "lmpc-ecu: warning: --rt: SCHED_FIFO priority 80 refused (%s); needs "
                 "CAP_SYS_NICE or an rtprio limit; continuing with normal scheduling\n", std::strerror(errno));
  } else {
    std::fprintf(stderr, "lmpc-ecu: --rt: SCHED_FIFO priority 80\n");
  }
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    std::fprintf(stderr, "lmpc-ecu: warning: --rt: mlockall refused (%s); needs CAP_IPC_LOCK or a "
                 "memlock limit; continuing with pageable memory\n", std::strerror(errno));
  } else {
    std::fprintf(stderr, "lmpc-ecu: --rt: memory locked\n");
  }
}

// SIGINT/SIGTERM are blocked and polled (no handler, no global flag).
bool blockStopSignals(sigset_t& set) {
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  return sigprocmask(SIG_BLOCK, &set, nullptr) == 0;
}

bool stopRequested(const sigset_t& set) {
  const timespec zero{0, 0};
  const int sig = sigtimedwait(&set, nullptr, &zero);
  if (sig > 0) std::fprintf(stderr, "lmpc-ecu: %s received\n", sig == SIGINT ? "SIGINT" : "SIGTERM");
  return sig > 0;
}

// One line, "name value" pairs (tools/sil --bus reads it back for the fault suite).
void printCounters(const char* label, const app::FaultCounters& c) {
  std::fprintf(stderr, "lmpc-ecu: %s:", label);
  for (const app::FaultCounterField& f : app::kFaultCounterFields) std::fprintf(stderr, " %s %u", f.name, c.*f.member);
  std::fprintf(stderr, "\n");
}

// The loop's configuration from the options: the controller's own, with the vehicle the
// options describe. Used for the route conditioning too (wheelbase, steering limit).
app::LoopConfig loopConfigOf(const Options& o) {
  app::LoopConfig cfg = app::loopConfigFor(o.controller);
  cfg.v_ref_mps = static_cast<Scalar>(o.speed_kmh / 3.6);
  cfg.mpc.reference_point_m = static_cast<Scalar>(o.reference_point_m);
  cfg.mpc.accel_max_mps2 = static_cast<Scalar>(o.accel_max_mps2);
  cfg.mpc.decel_max_mps2 = std::max(cfg.mpc.decel_max_mps2, static_cast<Scalar>(o.decel_max_mps2));
  if (std::isfinite(o.wheelbase_m)) cfg.mpc.wheelbase_m = static_cast<Scalar>(o.wheelbase_m);
  if (std::isfinite(o.delay_compensation_s)) cfg.mpc.delay_compensation_s = static_cast<Scalar>(o.delay_compensation_s);
  if (std::isfinite(o.steer_max_deg)) {  // the vehicle's limit: the MPC's bound and the envelope
    cfg.mpc.steer_max_rad = degToRad(static_cast<Scalar>(o.steer_max_deg));
    cfg.limits.steer_max_rad = cfg.mpc.steer_max_rad;
  }
  if (std::isfinite(o.steer_offset_rad)) {
    cfg.adaptation.steer_offset_stored = true;
    cfg.adaptation.steer_offset_stored_rad = static_cast<Scalar>(o.steer_offset_rad);
  }
  cfg.auto_engage = o.auto_engage;
  cfg.ready_distance_m = static_cast<Scalar>(o.ready_distance_m);
  cfg.ready_heading_rad = degToRad(static_cast<Scalar>(o.ready_heading_deg));
  cfg.route_id = static_cast<std::uint8_t>(o.route_id);
  cfg.wait_for_route = o.path == nullptr;  // no start-up route: one comes over CAN
  cfg.frame_epoch = static_cast<std::uint8_t>(o.frame_epoch);
  return cfg;
}

// What the controller assumes about the vehicle and the lifecycle, one line (start-up, --check).
void printVehicle(std::FILE* f, const char* prefix, const app::LoopConfig& c) {
  const app::SafetyLimits& l = c.limits;
  std::fprintf(f,
               "%svehicle: wheelbase %.3f m, reference point %.3f m ahead of the rear axle, delay compensation "
               "%.3f s, steering lag %s, yaw lag %s; MPC steer <= %.1f deg, %.2f..%.2f m/s, accel %.2f, decel %.2f "
               "m/s^2; safety table steer <= %.1f deg at %.1f deg/s, speed %.1f..%.1f m/s, accel %.2f, decel %.2f, "
               "safe-stop decel %.2f m/s^2; lifecycle %s, ready within %.2f m and %.1f deg, route id %u\n",
               prefix, static_cast<double>(c.mpc.wheelbase_m), static_cast<double>(c.mpc.reference_point_m),
               static_cast<double>(c.mpc.delay_compensation_s), c.mpc.model_steer_lag ? "identified online" : "not modelled",
               c.mpc.model_yaw_lag ? "identified online" : "not modelled", static_cast<double>(radToDeg(c.mpc.steer_max_rad)),
               static_cast<double>(c.mpc.speed_min_mps), static_cast<double>(c.mpc.speed_max_mps),
               static_cast<double>(c.mpc.accel_max_mps2), static_cast<double>(c.mpc.decel_max_mps2),
               static_cast<double>(radToDeg(l.steer_max_rad)), static_cast<double>(radToDeg(l.steer_rate_max_rps)),
               static_cast<double>(l.speed_min_mps), static_cast<double>(l.speed_max_mps),
               static_cast<double>(l.accel_max_mps2), static_cast<double>(l.decel_max_mps2),
               static_cast<double>(l.safe_stop_decel_mps2),
               c.auto_engage ? "auto-engage (SIL only)" : "VehicleRequest (Engage while Ready)",
               static_cast<double>(c.ready_distance_m), static_cast<double>(radToDeg(c.ready_heading_rad)),
               static_cast<unsigned>(c.route_id));
}

// The identified steering offset at exit, for the integrator to store and give back with
// --steer-offset-rad at the next start (also sent as ModelStatus.SteerOffset every step).
void printSteerOffset(const ModelCorrection& c) {
  std::fprintf(stderr, "lmpc-ecu: steering offset: %.5f rad, identified %s%s\n", static_cast<double>(c.steer_offset_rad),
               c.steer_offset_identified ? "yes" : "no", c.steer_offset_at_bound ? ", at its bound" : "");
}

template <class Loop>
class Runner {
 public:
  Runner(Loop& loop, EcuRouteReceiver& routes, hal::CanBus& bus, hal::MonotonicClock& clock, const sigset_t& sigs,
         std::FILE* report)
      : loop_(loop), routes_(routes), bus_(bus), clock_(clock), sigs_(sigs), report_(report) {}

  // Between two steps: a route accepted since the last step is adopted (logged), a refusal logged.
  void takeRoute(std::uint64_t now_us) {
    if (app::adoptPendingRoute(loop_, routes_, now_us)) {
      const EcuPath& p = loop_.path();
      std::fprintf(stderr, "lmpc-ecu: route %u in force: %d samples, %.1f m%s, from %.1f m along the route%s, "
                   "frame epoch %u\n",
                   static_cast<unsigned>(loop_.config().route_id), p.size(), static_cast<double>(p.length_m()),
                   p.closed() ? " (lap)" : "", static_cast<double>(loop_.windowStart_m()),
                   loop_.moreFollows() ? ", more follows" : "", static_cast<unsigned>(loop_.frameEpoch()));
    }
    const std::uint32_t refused = routeRefusals(loop_.counters());
    if (refused != reported_refusals_) {
      reported_refusals_ = refused;
      const auto why = static_cast<std::size_t>(routes_.lastRefusal());
      std::fprintf(stderr, "lmpc-ecu: route transfer %u refused: %s; route %u kept\n",
                   static_cast<unsigned>(routes_.refusedRouteId()),
                   why < std::size(protocol::kRouteRefusalNames) ? protocol::kRouteRefusalNames[why].name : "?",
                   static_cast<unsigned>(loop_.config().route_id));
    }
  }
  static std::uint32_t routeRefusals(const app::FaultCounters& c) {
    return c.route_refused_e2e + c.route_refused_order + c.route_refused_count + c.route_refused_checksum +
           c.route_refused_conditioning + c.route_refused_too_long + c.route_refused_timeout +
           c.route_refused_continuation;
  }

  void stepAndSend(std::uint64_t now_us) {
    const std::uint32_t bus_off = loop_.counters().bus_off;
    if (bus_off != reported_bus_off_) {
      std::fprintf(stderr, "lmpc-ecu: CAN bus-off (%u event(s) so far)%s\n", bus_off,
                   loop_.inBusOff() ? "; controller not yet restarted" : "");
      reported_bus_off_ = bus_off;
    }
    takeRoute(now_us);
    const app::StepOutput& out = loop_.step(now_us);
    app::sendOutputs(bus_, out, loop_);
    app::sendRouteStatus(bus_, loop_, routes_);
    if (out.state != last_state_) {
      if (out.state == protocol::EcuState::Standby) {  // why not Ready (docs/integration.md)
        std::fprintf(stderr, "lmpc-ecu: state %s -> Standby: NotReadyReasons 0x%02X\n", stateName(last_state_),
                     static_cast<unsigned>(loop_.notReadyReasons()));
      } else {
        std::fprintf(stderr, "lmpc-ecu: state %s -> %s%s%s\n", stateName(last_state_), stateName(out.state),
                     out.state == protocol::EcuState::SafeStop ? ": " : "",
                     out.state == protocol::EcuState::SafeStop ? app::toString(loop_.safeStopCause()) : "");
      }
      last_state_ = out.state;
    }
  }

  // Absolute deadlines; a late wake-up skips the missed periods instead of bursting.
  // The first SIGINT/SIGTERM latches a safe stop: the speed command ramps to 0 at the safe-stop
  // deceleration (steering keeps tracking), then the program waits up to kStandstillHold_s for
  // the measured standstill, sends the Released state and exits (0 at a standstill or when not
  // engaged, kExitNoStandstill when the hold time ran out). A second signal does not cut the
  // ramp: it only ends the wait for the standstill once the speed command is 0.
  int runPeriodic(std::uint32_t period_us) {
    std::uint64_t next = clock_.now_us() + period_us;
    bool stopping = false, second = false;
    std::uint64_t zero_since_us = 0;  // the speed command reached 0 (stopping), 0: not yet
    for (;;) {
      clock_.sleepUntil_us(next);
      const std::uint64_t now = clock_.now_us();
      if (now > next + period_us) {
        const std::uint64_t missed = (now - next) / period_us;
        std::fprintf(stderr, "lmpc-ecu: warning: woke %llu us late, %llu period(s) skipped\n",
                     static_cast<unsigned long long>(now - next), static_cast<unsigned long long>(missed));
        next += missed * period_us;
      }
      next += period_us;
      app::drainBus(bus_, loop_, routes_, now, kMaxFramesPerPeriod);
      if (stopRequested(sigs_)) {
        if (!stopping) {
          stopping = true;
          loop_.requestSafeStop();
          std::fprintf(stderr, "lmpc-ecu: stopping: speed command %.2f m/s ramps to 0 at %.2f m/s^2\n",
                       static_cast<double>(loop_.lastCommand()(kV)),
                       static_cast<double>(loop_.config().limits.safe_stop_decel_mps2));
        } else if (!second) {
          second = true;
          std::fprintf(stderr, "lmpc-ecu: second stop signal: exits once the speed command is 0\n");
        }
      }
      stepAndSend(now);
      if (!stopping) continue;
      if (!loop_.active()) return release(now, kExitOk, "not engaged");
      if (loop_.lastCommand()(kV) > 0) continue;  // the ramp (bounded: v / decel)
      if (zero_since_us == 0) zero_since_us = now;
      const app::InputSnapshot& in = loop_.lastInputs();
      if (in.odometry.valid && std::fabs(in.odometry.wheel_speed_mps) <= app::kStandstill_mps) {
        return release(now, kExitOk, "at a standstill");
      }
      if (second || now - zero_since_us >= static_cast<std::uint64_t>(kStandstillHold_s * 1e6)) {
        return release(now, kExitNoStandstill, second ? "second signal, speed command 0, no standstill measured"
                                                      : "speed command 0, no standstill measured within the hold time");
      }
    }
  }

  // The hand-back: ControllerDiag and Heartbeat with EcuState Released, no command frame.
  int release(std::uint64_t now_us, int rc, const char* why) {
    const app::StepOutput& out = loop_.release(now_us);
    app::sendOutputs(bus_, out, loop_);
    std::fprintf(stderr, "lmpc-ecu: state %s -> Released (%s)\n", stateName(last_state_), why);
    last_state_ = out.state;
    return rc;
  }

  // Lockstep (docs/app.md): the SIL harness is the time master; the rule is app::SilLockstep's
  // (app/sil_lockstep.hpp, also the in-process SIL's). Route frames are no period's input.
  int runLockstep(std::uint32_t period_us) {
    for (;;) {
      if (stopRequested(sigs_)) {
        // The run's record before the final safe-stop set (tools/sil --suite faults reads it
        // from --report).
        std::fprintf(stderr, "lmpc-ecu: safe-stop cause: %d (%s)\n", static_cast<int>(loop_.safeStopCause()),
                     app::toString(loop_.safeStopCause()));
        printCounters("faults before stop", loop_.counters());
        app::writeStopReport(report_, loop_.safeStopCause(), loop_.counters());
        loop_.requestSafeStop();
        if (loop_.active()) stepAndSend(lockstep_.tick_us() + period_us);  // one last, safe-stop command set
        printLockstepCounters();
        return kExitOk;
      }
      const hal::Status w = bus_.waitReadable(100000);
      if (w == -ETIMEDOUT) continue;
      if (w != hal::kOk) {
        std::fprintf(stderr, "lmpc-ecu: error: CAN wait failed (%s)\n", std::strerror(-w));
        return kExitRuntime;
      }
      hal::CanFrame f;
      while (bus_.receive(f) == hal::kOk) {
        if (EcuRouteReceiver::isRouteFrame(f.id)) {  // a transfer is not a period's input: no stamp
          routes_.onFrame(f, lockstep_.tick_us());
          continue;
        }
        if (lockstep_.onFrame(f, loop_, bus_) == Lockstep::Event::Tick) stepAndSend(lockstep_.tick_us());
      }
    }
  }

  void printLockstepCounters() const {
    std::fprintf(stderr, "lmpc-ecu: lockstep: bad_ticks %u frames_dropped %u\n", lockstep_.badTicks(),
                 lockstep_.framesDropped());
  }
  const app::SilLockstep<>& lockstep() const { return lockstep_; }

 private:
  static const char* stateName(protocol::EcuState s) {
    const auto i = static_cast<std::size_t>(s);
    return i < static_cast<std::size_t>(protocol::EcuState::Count) ? protocol::kEcuStateNames[i].name : "?";
  }

  Loop& loop_;
  EcuRouteReceiver& routes_;
  std::uint32_t reported_refusals_ = 0;
  hal::CanBus& bus_;
  hal::MonotonicClock& clock_;
  const sigset_t& sigs_;
  protocol::EcuState last_state_ = protocol::EcuState::Init;
  std::uint32_t reported_bus_off_ = 0;
  std::FILE* report_ = nullptr;
  // Lockstep: the frames of the current period, until its tick (no heap: a fixed array).
  using Lockstep = app::SilLockstep<>;
  Lockstep lockstep_;
};

void printBusCounters(const hal::CanCounters& c) {
  std::fprintf(stderr,
               "lmpc-ecu: can: tx_ok %u tx_dropped %u rx_ok %u rx_overflow %u error_frames %u bus_off %u\n",
               c.tx_ok, c.tx_dropped, c.rx_ok, c.rx_overflow, c.error_frames, c.bus_off);
}

// A refused parameter, named with its table, value and range (control/param_table.hpp).
void printRefusal(const params::Refusal& r) {
  std::fprintf(stderr, "lmpc-ecu: error: configuration rejected: %s.%s = %g %s outside [%g, %g] (docs/parameters.md)\n",
               r.table, r.name, r.value, r.unit, r.min, r.max);
}

template <class Dims>
int run(const Options& o, const EcuPath& path, const RouteOptions& route_options, hal::SocketCanBus& bus,
        const sigset_t& sigs, std::FILE* report) {
  hal::LinuxClock clock;
  app::LoopConfig cfg = loopConfigOf(o);
  // Lockstep: the harness's ticks are the clock and a step may take as long as the machine
  // needs (a TCG guest under load can exceed the period); StepTime is still measured and sent,
  // but a slow step is not an overrun of the simulated car, so the run does not depend on load.
  if (o.lockstep) cfg.limits.step_budget_us = UINT32_MAX;
  auto loop = std::make_unique<app::ControlLoop<Dims, EcuPath>>(cfg, path, clock);  // start-up heap
  if (!loop->configValid()) {
    const params::Refusal& r = loop->configRefusal();
    if (r.ok()) {
      std::fprintf(stderr, "lmpc-ecu: error: configuration rejected (path not loaded or antenna beyond %.0f m)\n",
                   static_cast<double>(app::kMaxReferencePoint_m));
    } else {
      printRefusal(r);
    }
    return kExitUsage;
  }
  char route_text[64];
  if (path.loaded()) {
    std::snprintf(route_text, sizeof route_text, "path %d points (%.1f m)", path.size(),
                  static_cast<double>(path.length_m()));
  } else {
    std::snprintf(route_text, sizeof route_text, "no route yet (waits for a route transfer)");
  }
  std::fprintf(stderr, "lmpc-ecu: %s on %s, controller %s, period %d ms, %.1f km/h, %s, "
               "reference point %.3f m ahead of the rear axle\n",
               o.lockstep ? "lockstep" : "periodic", o.ifname, app::toString(o.controller), o.period_ms,
               o.speed_kmh, route_text, static_cast<double>(cfg.mpc.reference_point_m));
  printVehicle(stderr, "lmpc-ecu: ", cfg);
  auto routes = std::make_unique<EcuRouteReceiver>(loop->faultCounters(), route_options, cfg.route_id);  // start-up heap
  if (!path.loaded()) routes->startWithoutRoute();
  Runner<app::ControlLoop<Dims, EcuPath>> runner(*loop, *routes, bus, clock, sigs, report);
  app::writeReadyReport(report, o.lockstep, o.controller, o.period_ms);
  const int rc = o.lockstep ? runner.runLockstep(Dims::kPeriodUs) : runner.runPeriodic(Dims::kPeriodUs);
  printCounters("faults", loop->counters());
  printBusCounters(bus.counters());
  printSteerOffset(loop->lmpc().adaptation().correction());
  app::writeExitReport(report, rc, loop->counters(), bus.counters(), runner.lockstep().badTicks(),
                       runner.lockstep().framesDropped());
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (!parseArgs(argc, argv, o)) {
    usage();
    return kExitUsage;
  }
  sigset_t sigs;
  if (!blockStopSignals(sigs)) {
    std::fprintf(stderr, "lmpc-ecu: error: cannot block SIGINT/SIGTERM (%s)\n", std::strerror(errno));
    return kExitRuntime;
  }
  auto path = std::make_unique<EcuPath>();
  std::vector<Scalar> xs(app::kRouteCapacity), ys(app::kRouteCapacity), vs(app::kRouteCapacity);  // start-up only
  const app::RouteFileResult fr = o.path == nullptr ? app::RouteFileResult{}
                                  : app::readRouteFile(o.path, {xs.data(), ys.data(), vs.data(), app::kRouteCapacity});
  if (fr.status != app::RouteFileStatus::Ok) {
    char msg[512];
    app::formatRouteError(fr, o.path, msg, sizeof msg);
    std::fprintf(stderr, "lmpc-ecu: error: --path %s\n", msg);
    return o.check ? kExitUsage : kExitPath;
  }
  if (o.path != nullptr && o.profile == SpeedProfile::File && !fr.has_speed) {
    std::fprintf(stderr, "lmpc-ecu: error: --speed-profile file: %s has no speed column (docs/routes.md)\n", o.path);
    return o.check ? kExitUsage : kExitPath;
  }
  const app::LoopConfig lc = loopConfigOf(o);
  // The route file's conditioning, also that of routes received over CAN.
  const RouteOptions ro = makeRouteOptions(
        o.closed, o.profile, static_cast<Scalar>(o.speed_kmh / 3.6), static_cast<Scalar>(o.lat_accel_max_mps2),
        static_cast<Scalar>(o.accel_max_mps2), static_cast<Scalar>(o.decel_max_mps2), lc.mpc.wheelbase_m,
        lc.mpc.steer_max_rad);
  if (o.path != nullptr) {  // the start-up route (without --path: none, one comes over CAN)
    RouteInput in;
    in.x_m = xs.data();
    in.y_m = ys.data();
    in.v_mps = fr.has_speed ? vs.data() : nullptr;
    in.n = fr.points;
    auto conditioner = std::make_unique<EcuConditioner>();  // start-up only
    const RouteReport rr = conditioner->condition(in, ro, *path);
    char text[400];
    if (rr.status != PathStatus::Ok) {
      app::formatRouteRefusal(rr, text, sizeof text);
      std::fprintf(stderr, "lmpc-ecu: error: --path %s: %s\n", o.path, text);
      return o.check ? kExitUsage : kExitPath;
    }
    app::formatRouteSummary(rr, text, sizeof text);
    std::fprintf(o.check ? stdout : stderr, "%sroute %s: %s\n", o.check ? "" : "lmpc-ecu: ", o.path, text);
    if (o.check) {
      printVehicle(stdout, "", lc);
      const params::Refusal r = app::validateLoopConfig(lc);
      if (!r.ok()) {
        printRefusal(r);
        return kExitUsage;
      }
      return kExitOk;
    }
  }
  if (o.rt) enterRealtime();

  hal::SocketCanBus bus;
  const hal::Status st = bus.open(o.ifname);
  if (st != hal::kOk) {
    std::fprintf(stderr, "lmpc-ecu: error: CAN interface %s: %s failed (%s)%s\n", o.ifname, bus.failedStep(),
                 std::strerror(-st), st == -EAFNOSUPPORT ? "; this kernel has no SocketCAN" : "");
    return kExitCan;
  }
  const hal::Status fs = bus.setFilterBlocks(app::kInputBlock, std::size(app::kInputBlock));
  if (fs != hal::kOk) {
    std::fprintf(stderr, "lmpc-ecu: error: CAN filters on %s (%s)\n", o.ifname, std::strerror(-fs));
    return kExitCan;
  }
  std::FILE* report = nullptr;  // closed by the exit
  if (o.report != nullptr && (report = std::fopen(o.report, "w")) == nullptr) {
    std::fprintf(stderr, "lmpc-ecu: error: --report %s: %s\n", o.report, std::strerror(errno));
    return kExitUsage;
  }
  const int rc = o.period_ms == 20 ? run<FastDims>(o, *path, ro, bus, sigs, report)
                                   : run<PaperDims>(o, *path, ro, bus, sigs, report);
  std::fprintf(stderr, "lmpc-ecu: exit %d\n", rc);
  return rc;
}
