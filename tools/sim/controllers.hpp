// Controllers as the SIL harness drives them: measurement in, command and diagnostics out.
#pragma once

#include <cmath>
#include <memory>
#include <ostream>
#include <string>

#include "control/mpc_config.hpp"
#include "control/qp_types.hpp"
#include "control/reference_path.hpp"
#include "control/route_conditioning.hpp"
#include "sim/paths.hpp"
#include "sim/runner.hpp"
#include "sim/sensors.hpp"

namespace lmpc::app {
struct LoopConfig;         // app/control_loop.hpp
enum class ControllerMode : std::uint8_t;  // app/control_loop.hpp
}  // namespace lmpc::app

namespace lmpc::sim {

constexpr int kHostPathCapacity = 16384;  // the Linux targets' route capacity (docs/routes.md)
using HostPath = ReferencePath<kHostPathCapacity>;
using HostConditioner = RouteConditioner<kHostPathCapacity>;

struct ControlOut {
  Input u = Input::Zero();
  State estimate = State::Zero();  // pose the MPC was given
  double ref_x_m = 0, ref_y_m = 0;
  double v_ref_mps = 0;
  bool route_end = false;  // the end of an open route reached at a standstill
  bool drift_flag = false;
  unsigned odo_faults = 0;  // odometry_fault bits (lmpc only)
  unsigned reason = 0;
  double dead_reckoning_s = 0;
  bool safe_stop = false;
  QpStatus qp_status = QpStatus::Solved;
  int qp_iterations = 0;
  bool qp_fallback = false;
  double steer_offset_est_rad = NAN;  // the identified steering offset (NaN: not reported)
};

class SimController {
 public:
  virtual ~SimController() = default;
  virtual void reset(const State& start, const Input& u_start, double v_ref_mps) = 0;
  virtual ControlOut step(const GnssMeasurement& gnss, const Odometry& odo, double t_s) = 0;
  // Writes the last step's QP as one JSON line (see --dump-qp).
  virtual void dumpQp(std::ostream& os, int step) const = 0;
  virtual const MpcConfig& config() const = 0;
};

// The route options of a run: its lap mode, speed profile and limits, the cruise speed, and the
// vehicle's steering limits for the curvature check.
RouteOptions routeOptionsFor(const RunSpec& spec, const MpcConfig& cfg);

// The run's speed increment bounds into cfg: the route's acceleration; braking at least the
// route's deceleration (the product may brake harder, productMpcConfig()).
void applyRouteLimits(const RunSpec& spec, MpcConfig& cfg);

// Conditions poly into out as the firmware would (the same code); false with a message that
// names the problem and where.
bool conditionRoute(const RunSpec& spec, const MpcConfig& cfg, const Polyline& poly, HostPath& out,
                    RouteReport* report, std::string& error);

// The firmware loop's mode of a controller kind (lmpc-ecu --controller).
app::ControllerMode modeOf(ControllerKind k);

// The firmware loop's configuration of a run: app::loopConfigFor() of its controller (the one
// mapping of a mode to weights, supervisor and adaptation), engaged by itself (--auto-engage), the
// antenna's place, the route's speed increments, --linearization, --adapt and --tune. False with
// a message for an unknown --tune name.
bool loopConfigForRun(const RunSpec& spec, app::LoopConfig& cfg, std::string& error);

// The run's controller: the firmware loop (ControlLoop over the loopback bus unless spec.bus
// names a SocketCAN interface: sim/bus_link.hpp), or with spec.direct the controller alone.
bool makeController(const RunSpec& spec, const Polyline& path, std::unique_ptr<SimController>& out,
                    std::string& error);

}  // namespace lmpc::sim
