// Localization drift injected into GNSS measurements, parsed from a command-line spec
// (SCENARIOS.md "Localization drift"; the paper's case is "step:5:6:10:10").
//
// Grammar: "none", or one or more comma-separated items, times in seconds of simulation time,
// each window T0 <= t < T1 (T1 may be "inf"):
//   step:T0:T1:DX_M:DY_M[:DPHI_DEG]   constant offset
//   ramp:T0:T1:VX_MPS:VY_MPS          offset V * (t - T0), removed at T1
//   walk:T0:T1:SIGMA_M                random walk, SIGMA_M per apply() per axis, removed at T1
//   outlier:T0:T1:PROB:MAG_M          with probability PROB per apply(), a MAG_M jump in a
//                                     random direction for that step only
//   heading:T0:T1:DPHI_DEG            heading offset only
// Offsets of several items add up.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "sim/sensors.hpp"

namespace lmpc::sim {

enum class DriftShape { Step, Ramp, Walk, Outlier, Heading };

struct DriftSegment {
  DriftShape shape = DriftShape::Step;
  double t0_s = 0.0;
  double t1_s = 0.0;
  double dx_m = 0.0;           // step
  double dy_m = 0.0;           // step
  double dheading_rad = 0.0;   // step, heading
  double vx_mps = 0.0;         // ramp
  double vy_mps = 0.0;         // ramp
  double sigma_m = 0.0;        // walk
  double probability = 0.0;    // outlier, per apply()
  double magnitude_m = 0.0;    // outlier

  bool contains(double t_s) const { return t0_s <= t_s && t_s < t1_s; }
};

struct DriftParseResult {
  bool ok = false;
  std::string error;  // empty when ok; names the item and the offending field otherwise
  std::vector<DriftSegment> segments;  // empty for "none"
};

DriftParseResult parseDriftSpec(const std::string& spec);

// Measurement minus truth, as added by the injector.
struct DriftOffset {
  double dx_m = 0.0;
  double dy_m = 0.0;
  double dheading_rad = 0.0;

  double position_m() const;
};

// SCENARIOS.md "Supervisor": within 0.5 m and 2 deg is clean, beyond 1.0 m or 5 deg is drifted,
// anything in between counts as neither.
enum class MeasurementClass { Clean, Ambiguous, Drifted };
MeasurementClass classifyMeasurementError(double position_error_m, double heading_error_rad);

class DriftInjector {
 public:
  // On a malformed spec ok() is false, error() says why and apply() changes nothing; the runner
  // must check ok() rather than run a silently drift-free experiment.
  DriftInjector(const std::string& spec, std::uint64_t seed);

  bool ok() const { return ok_; }
  const std::string& error() const { return error_; }
  const std::vector<DriftSegment>& segments() const { return segments_; }

  // Call exactly once per control step, with non-decreasing t_s: walk and outlier draw per call.
  void apply(double t_s, GnssMeasurement& gnss);

  // True when some item's window contains t_s (an outlier window is active even on steps
  // without a jump; use offset() for the size actually applied).
  bool active(double t_s) const;

  // Offset added by the most recent apply().
  const DriftOffset& offset() const { return offset_; }

 private:
  struct SegmentState {
    DriftSegment seg;
    std::mt19937_64 rng;      // one per item, so adding an item leaves the others' draws alone
    double walk_x_m = 0.0;
    double walk_y_m = 0.0;
  };

  bool ok_ = false;
  std::string error_;
  std::vector<DriftSegment> segments_;
  std::vector<SegmentState> states_;
  DriftOffset offset_;
};

}  // namespace lmpc::sim
