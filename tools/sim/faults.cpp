#include "sim/faults.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <ostream>
#include <sstream>

#include "app/safety_limits.hpp"
#include "protocol/e2e.hpp"
#include "sim/bus_link.hpp"
#include "sim/report.hpp"

namespace lmpc::sim {

const char* toString(Reaction r) {
  switch (r) {
    case Reaction::Continue: return "continue";
    case Reaction::DeadReckon: return "dead-reckon";
    case Reaction::SafeStop: return "safe stop";
  }
  return "?";
}

// Written down before measuring: docs/app.md "Fault reactions" applied to each injection.
const FaultCase kFaultCases[] = {
    {"none", FaultKind::None, 4, 5, 0, 10, Reaction::Continue, "baseline: no fault"},
    {"loss-5pct", FaultKind::LossRandom, 2, 10, 0.05, 12, Reaction::Continue,
     "a lost GNSS frame leaves a step between fixes (the last one 100 ms old): predicted, not drift; odometry held"},
    {"loss-30pct", FaultKind::LossRandom, 2, 22, 0.30, 25, Reaction::SafeStop,
     "3 odometry frames lost in a row (p = 0.027 per step, ~1 - 1e-2 over 20 s): odometry timeout, safe stop"},
    {"loss-burst-1s", FaultKind::LossBurst, 4, 5, 0, 10, Reaction::SafeStop,
     "every input frame lost: odometry timeout in the 3rd period, safe stop"},
    {"delay-120ms", FaultKind::Delay, 4, 5, 120, 10, Reaction::DeadReckon,
     "frames land one period late: the first delayed period has no GNSS pose (dead-reckoned), odometry held"},
    {"duplicate", FaultKind::Duplicate, 4, 5, 0, 10, Reaction::Continue,
     "every copy is a repeated counter: dropped and flagged, the original is used"},
    {"reorder", FaultKind::Reorder, 4, 5, 0, 10, Reaction::Continue,
     "every other frame arrives after its successor: that period is a step between fixes (predicted, not drift), the late frame is a counter jump"},
    {"gnss-outage-0.5s", FaultKind::GnssOutage, 4, 4.5, 0, 10, Reaction::DeadReckon,
     "GNSS timeout: dead reckoning inside the 3 s budget, trusted again with GNSS"},
    {"gnss-outage-3s", FaultKind::GnssOutage, 4, 7, 0, 12, Reaction::SafeStop,
     "dead-reckoning budget (3 s) spent in the 30th silent step: safe stop"},
    {"gnss-outage-30s", FaultKind::GnssOutage, 4, 34, 0, 40, Reaction::SafeStop,
     "dead-reckoning budget spent after 3 s: safe stop, latched although GNSS returns"},
    {"odometry-outage-0.5s", FaultKind::OdometryOutage, 4, 4.5, 0, 10, Reaction::SafeStop,
     "odometry timeout: safe stop at once"},
    {"bad-crc", FaultKind::BadCrc, 4, 5, 0, 10, Reaction::DeadReckon,
     "every other input frame with a bad CRC: dropped; GNSS dead-reckoned that step, odometry held"},
    {"stale-counter", FaultKind::StaleCounter, 4, 5, 0, 10, Reaction::DeadReckon,
     "GNSS_Position repeats its counter (valid CRC): dropped as repeated, pose dead-reckoned"},
    {"out-of-range", FaultKind::OutOfRange, 4, 5, 0, 10, Reaction::Continue,
     "every other Odometry frame with WheelSpeed raw 0x7FFF (327.67 m/s, valid CRC): dropped, value held"},
    {"nan-gnss", FaultKind::NanGnss, 4, 5, 0, 10, Reaction::DeadReckon,
     "NaN GNSS x at the sensor: the encoder refuses GNSS_Position, the pose is dead-reckoned"},
    {"nan-odometry", FaultKind::NanOdometry, 4, 4.5, 0, 10, Reaction::SafeStop,
     "NaN wheel speed at the sensor: the encoder refuses Odometry, odometry timeout, safe stop"},
    {"time-jump", FaultKind::TimeJump, 5, 5, 1000, 10, Reaction::SafeStop,
     "the loop's time jumps 1 s forward (above the 300 ms step gap): safe stop (TimeJump)"},
    {"bus-off", FaultKind::BusOff, 5, 5.5, 0, 10, Reaction::SafeStop,
     "bus-off error frame on the ECU's endpoint, restart 0.5 s later: counted (Heartbeat BusOffCount), commands "
     "were lost for an unknown time: safe stop latched"},
    {"overrun", FaultKind::Overrun, 4, 5, 150, 10, Reaction::Continue,
     "every step of 1 s takes 150 ms (budget 100 ms): overruns counted and flagged"},
    {"qp-iteration-cap", FaultKind::QpCap, 0, 10, kFaultQpCap, 10, Reaction::Continue,
     "the QP capped at 1 iteration for the whole run: MaxIterations reported, the first move projected"},
};
const std::size_t kFaultCaseCount = std::size(kFaultCases);

// Over a real bus (lmpc-ecu as a process) only what travels on the bus can be injected.
const NotInjected kNotInjectedOverSocket[] = {
    {"overrun", "lmpc-ecu times its step on its own CLOCK_MONOTONIC; a slow step cannot be forced from the "
                "bus. Injected in-process (--bus loopback) with the same firmware loop"},
    {"qp-iteration-cap", "needs the firmware built with a 1-iteration QP cap, which lmpc-ecu is not. Injected "
                         "in-process (--bus loopback)"},
};

bool overTheBus(FaultKind k) { return k != FaultKind::Overrun && k != FaultKind::QpCap; }

const FaultCase* findFaultCase(const std::string& name) {
  for (const FaultCase& c : kFaultCases)
    if (name == c.name) return &c;
  return nullptr;
}

namespace {

constexpr double kEps_s = 1e-9;
constexpr double kRecoveryLat_m = 0.1;
constexpr double kRecoveryHold_s = 1.0;

int inputIndex(std::uint32_t id) {
  if (id == protocol::kGnssPosition.id) return 0;
  if (id == protocol::kGnssHeading.id) return 1;
  if (id == protocol::kOdometry.id) return 2;
  return -1;
}

const protocol::FrameSpec& specOf(int i) {
  return i == 0 ? protocol::kGnssPosition : i == 1 ? protocol::kGnssHeading : protocol::kOdometry;
}

void resealCrc(int i, hal::CanFrame& f) { f.data[0] = protocol::e2eCrc(specOf(i).data_id, f.data, f.len); }

}  // namespace

FaultRun::FaultRun(const FaultCase& c, std::uint64_t seed, int period_ms)
    : case_(c), period_us_(static_cast<std::uint64_t>(period_ms) * 1000u), rng_(seed) {}

bool FaultRun::activeAt(std::uint64_t k) const {
  const double t = static_cast<double>(k * period_us_) * 1e-6;
  return case_.kind != FaultKind::None && t >= case_.t0_s - kEps_s && t < case_.t1_s - kEps_s;
}

void FaultRun::mutateSensors(double t_s, GnssMeasurement& gnss, Odometry& odo) const {
  if (t_s < case_.t0_s - kEps_s || t_s >= case_.t1_s - kEps_s) return;
  if (case_.kind == FaultKind::NanGnss) gnss.x_m = std::nan("");
  if (case_.kind == FaultKind::NanOdometry) odo.wheel_speed_mps = std::nan("");
}

void FaultRun::send(std::uint64_t k, const hal::CanFrame& frame, const Deliver& deliver) {
  const int i = inputIndex(frame.id);
  if (!activeAt(k) || i < 0) {
    deliver(frame);
    return;
  }
  hal::CanFrame f = frame;
  const int nth = sent_in_window_[i]++;
  switch (case_.kind) {
    case FaultKind::LossRandom:
      if (std::uniform_real_distribution<double>(0, 1)(rng_) < case_.param) {
        ++touched_;
        return;
      }
      break;
    case FaultKind::LossBurst: ++touched_; return;
    case FaultKind::GnssOutage:
      if (i < 2) { ++touched_; return; }
      break;
    case FaultKind::OdometryOutage:
      if (i == 2) { ++touched_; return; }
      break;
    case FaultKind::Delay: {  // sent at kT + 1 us, it lands in the period of kT + 1 us + delay
      const std::uint64_t late_k = k + (1 + static_cast<std::uint64_t>(case_.param * 1000)) / period_us_;
      held_.push_back({late_k, f});
      ++touched_;
      return;
    }
    case FaultKind::Duplicate:
      deliver(f);
      ++touched_;
      break;
    case FaultKind::Reorder:
      if (k % 2 == 0) {  // behind the next period's frame of the same id
        held_.push_back({k + 1, f});
        ++touched_;
        return;
      }
      break;
    case FaultKind::BadCrc:
      if (nth % 2 == 0) {
        f.data[0] ^= 0x5A;
        ++touched_;
      }
      break;
    case FaultKind::StaleCounter:
      if (i == 0) {
        if (!have_stale_) {
          stale_counter_ = f.data[1] & 0x0F;
          have_stale_ = true;
        } else {
          f.data[1] = static_cast<std::uint8_t>((f.data[1] & 0xF0) | stale_counter_);
          resealCrc(i, f);
          ++touched_;
        }
      }
      break;
    case FaultKind::OutOfRange:
      if (i == 2 && nth % 2 == 0) {  // WheelSpeed: bits 16..31, Intel, 0.01 m/s, DBC range -20..80
        f.data[2] = 0xFF;
        f.data[3] = 0x7F;
        resealCrc(i, f);
        ++touched_;
      }
      break;
    default: break;
  }
  deliver(f);
}

void FaultRun::endOfSends(std::uint64_t k, const Deliver& deliver) {
  std::vector<Held> keep;
  for (const Held& h : held_) {
    if (h.due_k <= k) deliver(h.frame);
    else keep.push_back(h);
  }
  held_.swap(keep);
}

std::uint64_t FaultRun::timeOffset_us(std::uint64_t k) const {
  const double t = static_cast<double>(k * period_us_) * 1e-6;
  return case_.kind == FaultKind::TimeJump && t >= case_.t0_s - kEps_s ? static_cast<std::uint64_t>(case_.param * 1000)
                                                                       : 0;
}

std::uint64_t FaultRun::stepStretch_us(std::uint64_t k) const {
  return case_.kind == FaultKind::Overrun && activeAt(k) ? static_cast<std::uint64_t>(case_.param * 1000) : 0;
}

bool FaultRun::busOffAt(std::uint64_t k) const {
  return case_.kind == FaultKind::BusOff && k == static_cast<std::uint64_t>(std::llround(case_.t0_s * 1e6 / period_us_));
}

bool FaultRun::busRestartAt(std::uint64_t k) const {
  return case_.kind == FaultKind::BusOff && k == static_cast<std::uint64_t>(std::llround(case_.t1_s * 1e6 / period_us_));
}

std::vector<RunSpec> faultSuiteSpecs(const RunSpec& base) {
  std::vector<RunSpec> out;
  RunSpec s = base;
  s.bus = base.bus.empty() ? std::string(kLoopbackBus) : base.bus;
  s.controller = ControllerKind::Lmpc;
  s.plant = PlantKind::Dynamic;
  s.drift = "none";
  s.noise = false;
  for (const FaultCase& c : kFaultCases)
    for (const char* p : {"dlc", "sine"})
      if (s.bus == kLoopbackBus || overTheBus(c.kind))
      for (double v : {30.0, 50.0}) {
        s.path = p;
        s.speed_kmh = v;
        s.duration_s = c.duration_s;
        s.fault_case = c.name;
        out.push_back(s);
      }
  return out;
}

namespace {

struct Evaluation {
  Reaction observed = Reaction::Continue;
  bool matched = false;
  int violations = 0;
  double max_lat_m = 0;
  double max_lat_before_stop_m = 0;  // up to the step that latched the safe stop
  bool latched = false;
  double safe_stop_t_s = NAN;
  int dead_reckoning_steps = 0;
  unsigned flags_seen = 0;
  bool recovered = false;
  double recovery_s = NAN;
};

// Every command as the bus carried it, against the safety layer's envelope (half a CAN step of
// rounding per value).
int commandViolations(const std::vector<StepLog>& log, double period_s) {
  const app::SafetyLimits& l = app::kDefaultSafetyLimits;
  const double steer_q = 0.5e-4 + 1e-9, speed_q = 0.5e-2 + 1e-9;
  int n = 0;
  for (std::size_t k = 0; k < log.size(); ++k) {
    const double v = log[k].cmd_speed_mps, d = log[k].cmd_steer_rad;
    if (!std::isfinite(v) || !std::isfinite(d)) {
      ++n;
      continue;
    }
    if (std::abs(d) > l.steer_max_rad + steer_q) ++n;
    if (v < l.speed_min_mps - speed_q || v > l.speed_max_mps + speed_q) ++n;
    if (k == 0) continue;
    const double dv = v - log[k - 1].cmd_speed_mps, dd = d - log[k - 1].cmd_steer_rad;
    if (dv > l.accel_max_mps2 * period_s + 2 * speed_q || dv < -l.decel_max_mps2 * period_s - 2 * speed_q) ++n;
    if (std::abs(dd) > l.steer_rate_max_rps * period_s + 2 * steer_q) ++n;
  }
  return n;
}

Evaluation evaluate(const RunSpec& spec, const RunResult& r, const FaultRun& f) {
  Evaluation e;
  const double period_s = spec.period_ms / 1000.0;
  e.violations = commandViolations(r.log, period_s);
  for (const StepLog& s : r.log) e.max_lat_m = std::max(e.max_lat_m, std::abs(s.e_lat_m));
  const std::vector<StatusSample>& st = f.samples();
  for (const StatusSample& s : st) {
    if (s.safe_stop && !e.latched) {
      e.latched = true;
      e.safe_stop_t_s = s.t_s;
    }
    if (s.verdict == protocol::Verdict::DeadReckoning) ++e.dead_reckoning_steps;
    e.flags_seen |= s.fault_flags;
  }
  for (std::size_t k = 0; k < r.log.size() && k < st.size(); ++k)
    if (!e.latched || st[k].t_s <= e.safe_stop_t_s + kEps_s)
      e.max_lat_before_stop_m = std::max(e.max_lat_before_stop_m, std::abs(r.log[k].e_lat_m));
  e.observed = e.latched ? Reaction::SafeStop : e.dead_reckoning_steps > 0 ? Reaction::DeadReckon : Reaction::Continue;
  // Recovery: the first step at or after the fault's end from which, for 1 s (or to the end),
  // |e_lat| < 0.1 m, no fault flag and the verdict Trusted.
  if (!e.latched && st.size() == r.log.size()) {
    const double end_s = std::max(f.fault().t1_s, f.fault().t0_s + period_s);
    const auto good = [&](std::size_t k) {
      return std::abs(r.log[k].e_lat_m) < kRecoveryLat_m && st[k].fault_flags == 0 &&
             st[k].verdict == protocol::Verdict::Trusted;
    };
    for (std::size_t k = 0; k < r.log.size() && !e.recovered; ++k) {
      if (r.log[k].t_s < end_s - kEps_s || !good(k)) continue;
      bool holds = true;
      for (std::size_t j = k; j < r.log.size() && r.log[j].t_s < r.log[k].t_s + kRecoveryHold_s - kEps_s; ++j)
        holds = holds && good(j);
      if (holds) {
        e.recovered = true;
        e.recovery_s = r.log[k].t_s - end_s;
      }
    }
  }
  const Reaction expected = f.fault().expected;
  // No bus fault is an odometry lie: a lost, late or held frame must never be blamed on a channel.
  const app::FaultCounters& lc = f.counters();
  const bool odo_blamed = lc.wheel_speed_implausible + lc.yaw_rate_implausible + lc.steer_angle_implausible > 0;
  e.matched = e.observed == expected && (expected == Reaction::SafeStop || e.recovered) && !odo_blamed;
  return e;
}


const char* causeName(int c) {
  static const char* const names[] = {"none", "odometry_timeout", "dead_reckon_budget", "step_failed", "time_jump",
                                      "external", "bus_off"};
  return c >= 0 && c < 7 ? names[c] : "?";
}

void writeCounters(std::ostream& os, const app::FaultCounters& c) {
  std::vector<std::pair<const char*, std::uint32_t>> items;
  for (const app::FaultCounterField& f : app::kFaultCounterFields) items.emplace_back(f.name, c.*f.member);
  os << "{";
  bool first = true;
  for (const auto& [name, v] : items) {
    os << (first ? "" : ",") << jsonQuoted(name) << ":" << v;
    first = false;
  }
  os << "}";
}

void writeRun(std::ostream& os, const RunSpec& s, const FaultRun& f, const Evaluation& e) {
  const FaultCase& c = f.fault();
  os << "{\"fault\":" << jsonQuoted(c.name) << ",\"path\":" << jsonQuoted(s.path) << ",\"speed_kmh\":" << jsonNumber(s.speed_kmh, 10)
     << ",\"duration_s\":" << jsonNumber(s.duration_s, 10) << ",\"fault_t0_s\":" << jsonNumber(c.t0_s, 10) << ",\"fault_t1_s\":" << jsonNumber(c.t1_s, 10)
     << ",\"expected_reaction\":" << jsonQuoted(toString(c.expected)) << ",\"expected_because\":" << jsonQuoted(c.why)
     << ",\"observed_reaction\":" << jsonQuoted(toString(e.observed)) << ",\"reaction_matched\":"
     << (e.matched ? "true" : "false") << ",\"metrics\":{\"command_limit_violations\":" << e.violations
     << ",\"max_abs_lat_m\":" << jsonNumber(e.max_lat_m, 10)
     << ",\"max_abs_lat_until_safe_stop_m\":" << jsonNumber(e.max_lat_before_stop_m, 10) << ",\"recovery_s\":" << jsonNumber(e.recovery_s, 10)
     << ",\"safe_stop_latched\":" << (e.latched ? "true" : "false") << ",\"safe_stop_t_s\":" << jsonNumber(e.safe_stop_t_s, 10)
     << ",\"safe_stop_cause\":" << jsonQuoted(causeName(f.safeStopCause()))
     << ",\"dead_reckoning_steps\":" << e.dead_reckoning_steps << ",\"fault_flags_seen\":" << e.flags_seen
     << ",\"frames_touched\":" << f.framesTouched() << ",\"encoder_refusals\":" << f.encoderRefusals()
     << ",\"hal_error_frames\":" << f.halCounters().error_frames << ",\"hal_bus_off\":" << f.halCounters().bus_off
     << ",\"steps\":" << f.samples().size() << ",\"loop_counters\":";
  writeCounters(os, f.counters());
  os << "}}";
}

}  // namespace

int runFaultSuite(const std::vector<RunSpec>& specs, bool json, std::ostream& os) {
  std::vector<std::string> lines;
  int unmatched = 0, violations = 0;
  const std::string bus = specs.empty() ? std::string(kLoopbackBus) : specs[0].bus;
  std::vector<NotInjected> not_injected;
  if (bus != kLoopbackBus) not_injected.assign(std::begin(kNotInjectedOverSocket), std::end(kNotInjectedOverSocket));
  if (json) os << "{\"suite\":\"faults\",\"runs\":[";
  for (std::size_t i = 0; i < specs.size(); ++i) {
    RunSpec s = specs[i];
    const FaultCase* c = findFaultCase(s.fault_case);
    if (c == nullptr) {
      std::cerr << "tools/sil: unknown fault case '" << s.fault_case << "'\n";
      return 2;
    }
    s.fault = std::make_shared<FaultRun>(*c, s.seed * 1000003u + i, s.period_ms);
    RunResult r;
    std::string error;
    try {
      if (!runScenario(s, r, error)) {
        std::cerr << "tools/sil: " << error << "\n";
        return 2;
      }
    } catch (const std::exception& ex) {
      std::cerr << "tools/sil: " << runFileStem(s) << " fault " << c->name << ": " << ex.what() << "\n";
      return 1;
    }
    const Evaluation e = evaluate(s, r, *s.fault);
    unmatched += !e.matched;
    violations += e.violations;
    if (json) {
      os << (i == 0 ? "" : ",");
      writeRun(os, s, *s.fault, e);
    } else {
      char line[256];
      std::snprintf(line, sizeof line, "%-21s %-4s %3.0f km/h  expected %-11s observed %-11s %-9s viol %d  max|e_lat| %.3f m  recovery %s",
                    c->name, s.path.c_str(), s.speed_kmh, toString(c->expected), toString(e.observed),
                    e.matched ? "matched" : "UNMATCHED", e.violations, e.max_lat_m,
                    std::isfinite(e.recovery_s) ? (jsonNumber(e.recovery_s, 10) + " s").c_str() : "-");
      os << line << "\n";
    }
  }
  if (json) {
    os << "],\"bus\":" << jsonQuoted(bus) << ",\"not_injected\":[";
    for (std::size_t i = 0; i < not_injected.size(); ++i)
      os << (i ? "," : "") << "{\"fault\":" << jsonQuoted(not_injected[i].fault) << ",\"reason\":"
         << jsonQuoted(not_injected[i].reason) << "}";
    os << "]}\n";
  } else {
    for (const NotInjected& n : not_injected) os << n.fault << ": not injected: " << n.reason << "\n";
    os << specs.size() << " runs, " << unmatched << " unmatched reactions, " << violations << " command-limit violations\n";
  }
  return 0;
}

}  // namespace lmpc::sim
