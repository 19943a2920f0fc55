// Fault injection for the SIL over the loopback bus (tools/sil --suite faults): the firmware's
// ControlLoop with its E2E checks and safety layer, fed frames that are lost, delayed,
// duplicated, reordered, corrupted or out of range, with sensor NaNs, outages, a time jump,
// bus-off and slow steps. The expected reaction of every case is const data (kFaultCases, from
// docs/app.md "Fault reactions"); the suite measures the observed one (docs/faults.md).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "app/fault_counters.hpp"
#include "hal/can_bus.hpp"
#include "hal/linux/linux_clock.hpp"
#include "protocol/messages.hpp"
#include "sim/runner.hpp"
#include "sim/sensors.hpp"

namespace lmpc::sim {

// What the car does about a fault, as seen on the bus (ControllerStatus).
enum class Reaction {
  Continue,    // no step dead-reckoned, no safe stop (faults may be counted and flagged)
  DeadReckon,  // steps with Verdict DeadReckoning, no safe stop
  SafeStop,    // SafeStopRequest latched
};
const char* toString(Reaction r);

enum class FaultKind {
  None, LossRandom, LossBurst, Delay, Duplicate, Reorder, GnssOutage, OdometryOutage, BadCrc,
  StaleCounter, OutOfRange, NanGnss, NanOdometry, TimeJump, BusOff, Overrun,
  QpCap  // the whole run with the loop's QP capped at kFaultQpCap iterations
};
constexpr int kFaultQpCap = 1;

struct FaultCase {
  const char* name;
  FaultKind kind;
  double t0_s, t1_s;   // the fault acts for t0 <= t < t1 (simulated time of the step)
  double param;        // loss probability, delay ms, jump ms, stretch ms; unused otherwise
  double duration_s;   // run length
  Reaction expected;
  const char* why;     // the rule of docs/app.md behind the expectation
};

extern const FaultCase kFaultCases[];
extern const std::size_t kFaultCaseCount;
const FaultCase* findFaultCase(const std::string& name);

// Faults the suite cannot inject on its bus, with the reason (JSON "not_injected", docs/faults.md).
struct NotInjected { const char* fault; const char* reason; };

// The ControllerStatus of one step as the harness decoded it.
struct StatusSample {
  double t_s = 0;
  std::uint8_t fault_flags = 0;
  protocol::Verdict verdict = protocol::Verdict::Init;
  bool safe_stop = false;
};

// MonotonicClock for the in-process loop's step time: CLOCK_MONOTONIC, plus a stretch that the
// first read after stretchNextRead() adds to every later read, so the loop's step (which reads
// at entry and before encoding) measures a slow step.
class FaultClock final : public hal::MonotonicClock {
 public:
  void stretchNextRead(std::uint64_t us) { stretch_us_ = us; }

 private:
  std::uint64_t driverNow_us() const override {
    const std::uint64_t t = real_.now_us() + extra_us_;
    extra_us_ += stretch_us_;
    stretch_us_ = 0;
    return t;
  }
  hal::Status driverSleepUntil_us(std::uint64_t deadline_us) override { return real_.sleepUntil_us(deadline_us); }

  hal::LinuxClock real_;
  mutable std::uint64_t extra_us_ = 0;
  mutable std::uint64_t stretch_us_ = 0;
};

// One run's injector and record: bus_link calls the hooks, the suite reads the record.
class FaultRun {
 public:
  using Deliver = std::function<void(const hal::CanFrame&)>;

  FaultRun(const FaultCase& c, std::uint64_t seed, int period_ms);
  const FaultCase& fault() const { return case_; }

  // Sensor level, before encoding (NaN cases).
  void mutateSensors(double t_s, GnssMeasurement& gnss, Odometry& odo) const;
  void countEncoderRefusal() { ++encoder_refusals_; }
  // Send path of step k: each frame that reaches the bus now goes to deliver, in bus order.
  void send(std::uint64_t k, const hal::CanFrame& f, const Deliver& deliver);
  // After the step's own frames: the held-back frames due in this period.
  void endOfSends(std::uint64_t k, const Deliver& deliver);

  // Loop-side hooks of the loopback link for step k.
  std::uint64_t timeOffset_us(std::uint64_t k) const;
  std::uint64_t stepStretch_us(std::uint64_t k) const;
  bool busOffAt(std::uint64_t k) const;
  bool busRestartAt(std::uint64_t k) const;

  void observeStatus(double t_s, const protocol::ControllerStatus& s) { samples_.push_back({t_s, s.fault_flags, s.verdict, s.safe_stop_request}); }
  void recordLoop(const app::FaultCounters& c, const hal::CanCounters& hal, int safe_stop_cause) {
    counters_ = c;
    hal_ = hal;
    safe_stop_cause_ = safe_stop_cause;
  }

  const std::vector<StatusSample>& samples() const { return samples_; }
  const app::FaultCounters& counters() const { return counters_; }
  const hal::CanCounters& halCounters() const { return hal_; }
  int safeStopCause() const { return safe_stop_cause_; }
  int framesTouched() const { return touched_; }
  int encoderRefusals() const { return encoder_refusals_; }

 private:
  bool activeAt(std::uint64_t k) const;
  struct Held { std::uint64_t due_k; hal::CanFrame frame; };

  FaultCase case_;
  std::uint64_t period_us_;
  std::mt19937_64 rng_;
  std::vector<Held> held_;
  std::vector<StatusSample> samples_;
  app::FaultCounters counters_;
  hal::CanCounters hal_;
  int safe_stop_cause_ = 0;
  int touched_ = 0;
  int encoder_refusals_ = 0;
  int sent_in_window_[3] = {};
  std::uint8_t stale_counter_ = 0;
  bool have_stale_ = false;
};

// The suite's runs: both paths at 30 and 50 km/h, every case, over base.bus (empty: the loopback
// bus); over a SocketCAN interface the cases that travel on the bus.
std::vector<RunSpec> faultSuiteSpecs(const RunSpec& base);
// Runs them, prints the table or (json) the document; returns the exit status.
int runFaultSuite(const std::vector<RunSpec>& specs, bool json, std::ostream& os);

}  // namespace lmpc::sim
