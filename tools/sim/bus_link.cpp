#include "sim/bus_link.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>

#include "app/bus_io.hpp"
#include "app/control_loop.hpp"
#include "app/ecu_report.hpp"
#include "app/sil_lockstep.hpp"
#include "hal/linux/linux_clock.hpp"
#include "hal/loopback/loopback_pair.hpp"
#include "hal/socketcan/socketcan_bus.hpp"
#include "sim/faults.hpp"
#include "sim/qp_dump.hpp"
#include "sim/quantize.hpp"

namespace lmpc::sim {

namespace {

constexpr std::uint32_t kReplyTimeout_us = 5000000;   // per step; TCG guests are slow, not that slow
constexpr int kEcuStartTimeout_ms = 20000;
// Everything the ECU sends, so that the log of a bus run is the log of a loopback run.
constexpr std::uint32_t kOutputIds[] = {protocol::kSteeringCommand.id, protocol::kSpeedCommand.id,
                                        protocol::kControllerDiag.id, protocol::kControllerStatus.id,
                                        protocol::kModelStatus.id, protocol::kHeartbeat.id};

std::uint64_t nowUs(clockid_t clock) {
  timespec ts{};
  clock_gettime(clock, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1000000u + static_cast<std::uint64_t>(ts.tv_nsec) / 1000u;
}

std::string hex3(std::uint32_t id) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%03X", id);
  return b;
}

// can-utils log format (candump -L), replayable with canplayer.
class CandumpLog {
 public:
  CandumpLog(const std::string& file, const std::string& iface) : iface_(iface) {
    if (file.empty()) return;
    f_ = std::fopen(file.c_str(), "a");
    if (f_ == nullptr) throw BusError("--candump: cannot append to '" + file + "': " + std::strerror(errno));
  }
  ~CandumpLog() {
    if (f_ != nullptr) std::fclose(f_);
  }
  void write(const hal::CanFrame& f, std::uint64_t realtime_us) {
    if (f_ == nullptr) return;
    std::fprintf(f_, "(%llu.%06llu) %s %03X#", static_cast<unsigned long long>(realtime_us / 1000000u),
                 static_cast<unsigned long long>(realtime_us % 1000000u), iface_.c_str(), f.id);
    for (int i = 0; i < f.len; ++i) std::fprintf(f_, "%02X", f.data[i]);
    std::fputc('\n', f_);
  }

 private:
  std::string iface_;
  std::FILE* f_ = nullptr;
};

// The harness's end of the bus and the firmware behind it.
class Link {
 public:
  virtual ~Link() = default;
  virtual void send(const hal::CanFrame& f) = 0;
  // False after timeout_us without a frame; throws BusError when the firmware is gone.
  virtual bool receive(hal::CanFrame& f, std::uint32_t timeout_us) = 0;
  // Asks the firmware to stop (lockstep: one last safe-stop command set), then waits for it.
  virtual void requestStop() = 0;
  virtual void finish() = 0;
  // CLOCK_REALTIME of a received frame, for the log.
  virtual std::uint64_t realtimeOf(const hal::CanFrame& f) const = 0;
  // --suite faults: a bus-off (or the controller's restart) reported to the ECU before the tick.
  virtual void injectBusState(bool bus_off) = 0;
  // --suite faults, in-process only: the next step takes this much longer (overrun).
  virtual void stretchNextStep(std::uint64_t) {}
  // --suite faults: the ECU's counters and safe-stop cause once it has stopped.
  virtual void recordInto(FaultRun&) {}
  // In-process only: what the loop's controller computed but no frame carries (the pose it was
  // given, the reference point, the reference speed, the QP fallback, the identified steering
  // offset, which odometry channels are implausible, the supervisor's drift flag under a latched
  // safe stop); over a real bus these stay NaN / false (the channels: bit 0 for any; the drift
  // flag: the verdict DeadReckoning only).
  virtual void readInternals(ControlOut&) const {}
  virtual void dumpQp(std::ostream&, int) const {}
};

// lmpc-ecu as a child process; its stderr is kept for error messages only (what it did comes
// from its --report file, app/ecu_report.hpp).
class EcuProcess {
 public:
  EcuProcess(const std::vector<std::string>& argv) {
    int fds[2];
    if (pipe2(fds, O_CLOEXEC) != 0) throw BusError(std::string("pipe: ") + std::strerror(errno));
    pid_ = fork();
    if (pid_ < 0) throw BusError(std::string("fork: ") + std::strerror(errno));
    if (pid_ == 0) {
      dup2(fds[1], 2);
      std::vector<char*> args;
      for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      execv(args[0], args.data());
      std::fprintf(stderr, "lmpc-ecu: cannot execute %s: %s\n", args[0], std::strerror(errno));
      _exit(127);
    }
    close(fds[1]);
    fd_ = fds[0];
    fcntl(fd_, F_SETFL, O_NONBLOCK);
  }
  ~EcuProcess() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (fd_ >= 0) close(fd_);
  }

  // Waits until ready() (lmpc-ecu's report says the socket is open and the loop runs), or
  // the process's end.
  template <class Ready>
  void waitReady(const Ready& ready) {
    const std::uint64_t deadline = nowUs(CLOCK_MONOTONIC) + kEcuStartTimeout_ms * 1000ull;
    while (!ready()) {
      if (!alive()) throw BusError("lmpc-ecu did not start: " + describe());
      const std::uint64_t now = nowUs(CLOCK_MONOTONIC);
      if (now >= deadline) throw BusError("lmpc-ecu did not report ready within 20 s: " + describe());
      pollfd p{fd_, POLLIN, 0};
      poll(&p, 1, 50);
      drain();
    }
  }
  bool alive() {
    if (exited_) return false;
    int st = 0;
    if (waitpid(pid_, &st, WNOHANG) == pid_) {
      exited_ = true;
      status_ = st;
      drain();
    }
    return !exited_;
  }
  void terminate() {
    if (alive()) kill(pid_, SIGTERM);
  }
  // Waits for the exit; false if it had to be killed.
  bool wait(int timeout_ms) {
    for (int i = 0; i < timeout_ms / 10 && alive(); ++i) usleep(10000);
    if (!alive()) return true;
    kill(pid_, SIGKILL);
    waitpid(pid_, &status_, 0);
    exited_ = true;
    return false;
  }
  std::string describe() {
    drain();
    std::string s = exited_ ? (WIFEXITED(status_) ? "exited with status " + std::to_string(WEXITSTATUS(status_))
                                                  : "killed by signal " + std::to_string(WTERMSIG(status_)))
                            : "running";
    const std::string tail = log_.size() > 1500 ? log_.substr(log_.size() - 1500) : log_;
    return s + (tail.empty() ? "" : "; its stderr:\n" + tail);
  }
 private:
  void drain() {
    char buf[4096];
    ssize_t n;
    while (fd_ >= 0 && (n = read(fd_, buf, sizeof buf)) > 0) log_.append(buf, static_cast<size_t>(n));
  }

  pid_t pid_ = -1;
  int fd_ = -1;
  bool exited_ = false;
  int status_ = 0;
  std::string log_;
};

std::string ecuBinary() {
  if (const char* e = std::getenv("LMPC_ECU")) return e;
  return LMPC_ECU_PATH;
}

class SocketLink final : public Link {
 public:
  SocketLink(const RunSpec& spec, const Polyline& path) : ifname_(spec.bus) {
    hal::SocketCanConfig cfg;
    cfg.tx_retries = 20;
    cfg.tx_retry_budget_us = 200000;  // vcan never drops, but a tc qdisc or a real bus might
    if (bus_.setFilters(kOutputIds, std::size(kOutputIds)) != hal::kOk) throw BusError("CAN filters");
    const hal::Status st = bus_.open(ifname_.c_str(), cfg);
    if (st != hal::kOk) {
      throw BusError("--bus " + ifname_ + ": " + bus_.failedStep() + " failed (" + std::strerror(-st) + ")" +
                     (st == -EAFNOSUPPORT ? "; this kernel has no SocketCAN" : ""));
    }
    char rtmpl[] = "/tmp/lmpc-sil-report-XXXXXX";
    const int rfd = mkstemp(rtmpl);
    if (rfd < 0) throw BusError(std::string("report file: ") + std::strerror(errno));
    close(rfd);
    report_ = rtmpl;
    char tmpl[] = "/tmp/lmpc-sil-path-XXXXXX";
    const int fd = mkstemp(tmpl);
    if (fd < 0) throw BusError(std::string("path file: ") + std::strerror(errno));
    close(fd);
    csv_ = tmpl;
    std::ofstream os(csv_);
    const bool speeds = path.v_mps.size() == path.x_m.size();
    os << (speeds ? "x_m,y_m,v_mps\n" : "x_m,y_m\n");
    char line[120];
    for (size_t i = 0; i < path.x_m.size(); ++i) {
      if (speeds) std::snprintf(line, sizeof line, "%.17g,%.17g,%.17g\n", path.x_m[i], path.y_m[i], path.v_mps[i]);
      else std::snprintf(line, sizeof line, "%.17g,%.17g\n", path.x_m[i], path.y_m[i]);
      os << line;
    }
    if (!os.flush()) throw BusError("path file: cannot write " + csv_);
    auto num = [](double v) {
      char b[32];
      std::snprintf(b, sizeof b, "%.17g", v);
      return std::string(b);
    };
    ecu_ = std::make_unique<EcuProcess>(std::vector<std::string>{
        ecuBinary(), "--can", ifname_, "--path", csv_, "--lockstep", "--auto-engage", "--speed-kmh", num(spec.speed_kmh), "--period-ms",
        std::to_string(spec.period_ms), "--controller", app::toString(modeOf(spec.controller)),
        "--reference-point-m", num(referencePoint_m(spec)), "--closed", toString(spec.closed), "--speed-profile",
        toString(spec.speed_profile), "--lat-accel-max", num(spec.lat_accel_max_mps2), "--accel-max",
        num(spec.accel_max_mps2), "--decel-max", num(spec.decel_max_mps2), "--report", report_});
    ecu_->waitReady([this] { return readReport(app::ReportEvent::Kind::Ready) != nullptr; });
  }
  ~SocketLink() override {
    std::remove(csv_.c_str());
    std::remove(report_.c_str());
  }

  void send(const hal::CanFrame& f) override {
    const hal::Status st = bus_.send(f);
    if (st != hal::kOk) throw BusError("--bus " + ifname_ + ": send of " + hex3(f.id) + " failed (" + std::strerror(-st) + ")");
  }
  bool receive(hal::CanFrame& f, std::uint32_t timeout_us) override {
    const std::uint64_t deadline = nowUs(CLOCK_MONOTONIC) + timeout_us;
    for (;;) {
      if (bus_.receive(f) == hal::kOk) return true;
      if (!ecu_->alive()) {
        if (!stopping_) throw BusError("lmpc-ecu " + ecu_->describe());
        return bus_.receive(f) == hal::kOk;  // stopped: what it sent last is already queued
      }
      const std::uint64_t now = nowUs(CLOCK_MONOTONIC);
      if (now >= deadline) return false;
      const std::uint64_t left = deadline - now;
      bus_.waitReadable(static_cast<std::uint32_t>(left < 100000 ? left : 100000));
    }
  }
  void requestStop() override {
    stopping_ = true;
    ecu_->terminate();
  }
  void finish() override {
    if (!ecu_->wait(3000)) std::fprintf(stderr, "tools/sil: warning: lmpc-ecu did not stop on SIGTERM; killed\n");
  }
  void injectBusState(bool bus_off) override {
    const hal::Status st = bus_.sendErrorFrame(bus_off);
    if (st != hal::kOk) throw BusError("--bus " + ifname_ + ": error frame refused (" + std::strerror(-st) + ")");
  }
  // From lmpc-ecu's report: the stop event (cause and counters at the stop request) and the
  // exit event (the HAL's counters): what LoopbackLink records in-process.
  void recordInto(FaultRun& run) override {
    const app::ReportEvent* stop = readReport(app::ReportEvent::Kind::Stop);
    const app::ReportEvent* exit = readReport(app::ReportEvent::Kind::Exit);
    if (stop == nullptr || exit == nullptr)
      throw BusError("lmpc-ecu's --report " + report_ + " has no " + (stop == nullptr ? "stop" : "exit") + " event");
    run.recordLoop(stop->faults, exit->can, static_cast<int>(stop->cause));
  }
  std::uint64_t realtimeOf(const hal::CanFrame& f) const override {
    const std::uint64_t mono = nowUs(CLOCK_MONOTONIC), real = nowUs(CLOCK_REALTIME);
    return real - (mono > f.stamp_us ? mono - f.stamp_us : 0);
  }
  std::string describeEcu() { return ecu_->describe(); }

 private:
  // The report's last event of that kind read so far, or nullptr; a malformed event line ends
  // the run (the format is the ECU's contract, app/ecu_report.hpp).
  const app::ReportEvent* readReport(app::ReportEvent::Kind kind) {
    std::ifstream is(report_);
    std::string line;
    events_.clear();
    while (std::getline(is, line)) {
      if (is.eof()) break;  // no '\n' yet: the line is still being written
      const app::ReportEvent e = app::readReportLine(line.c_str());
      if (!e.ok) throw BusError("lmpc-ecu's --report: unreadable line '" + line + "'");
      events_.push_back(e);
    }
    for (auto it = events_.rbegin(); it != events_.rend(); ++it)
      if (it->kind == kind) return &*it;
    return nullptr;
  }

  std::string ifname_;
  hal::SocketCanBus bus_;
  std::string csv_, report_;
  std::vector<app::ReportEvent> events_;
  std::unique_ptr<EcuProcess> ecu_;
  bool stopping_ = false;
};

// The firmware loop in-process behind a loopback pair, stepped by lmpc-ecu's lockstep rule
// (app/sil_lockstep.hpp, the same code as lmpc-ecu --lockstep).
template <class Dims, int MaxQpIterations = 100>
class LoopbackLink final : public Link {
 public:
  LoopbackLink(const RunSpec& spec, const Polyline& path) : pair_(clock_), fault_(spec.fault) {
    path_ = std::make_unique<HostPath>();
    app::LoopConfig cfg;
    std::string error;
    if (!loopConfigForRun(spec, cfg, error)) throw BusError(error);
    // As lmpc-ecu --lockstep: the harness's ticks are the clock, a step may take as long as the
    // machine needs, so the figures do not depend on load. The fault suite keeps the budget
    // (its overrun case stretches the step past it).
    if (!spec.fault) cfg.limits.step_budget_us = UINT32_MAX;
    if (!conditionRoute(spec, cfg.mpc, path, *path_, nullptr, error)) throw BusError("loopback: " + error);
    loop_ = std::make_unique<app::ControlLoop<Dims, HostPath, MaxQpIterations>>(cfg, *path_, clock_);
    if (!loop_->configValid()) {
      const params::Refusal& r = loop_->configRefusal();
      char why[200];
      if (r.ok()) std::snprintf(why, sizeof why, "path not loaded or antenna too far out");
      else std::snprintf(why, sizeof why, "%s.%s = %g %s outside [%g, %g]", r.table, r.name, r.value, r.unit, r.min, r.max);
      throw BusError(std::string("the firmware loop refuses the configuration: ") + why);
    }
    pair_.a().setFilterBlocks(app::kInputBlock, std::size(app::kInputBlock));
  }
  void send(const hal::CanFrame& f) override {
    if (pair_.b().send(f) != hal::kOk) throw BusError("loopback: send of " + hex3(f.id) + " failed");
    service();
  }
  bool receive(hal::CanFrame& f, std::uint32_t) override { return pair_.b().receive(f) == hal::kOk; }
  void requestStop() override {
    stopped_cause_ = static_cast<int>(loop_->safeStopCause());
    stopped_counters_ = loop_->counters();
    loop_->requestSafeStop();
    if (loop_->active()) stepAndSend(lockstep_.tick_us() + Dims::kPeriodUs);  // lmpc-ecu's last set
  }
  void finish() override {}
  std::uint64_t realtimeOf(const hal::CanFrame&) const override { return nowUs(CLOCK_REALTIME); }
  void injectBusState(bool bus_off) override {
    if (bus_off) pair_.a().injectErrorFrame(true);
    else pair_.a().injectRestart();
  }
  void stretchNextStep(std::uint64_t us) override { stretch_us_ = us; }
  void recordInto(FaultRun& run) override { run.recordLoop(stopped_counters_, pair_.a().counters(), stopped_cause_); }
  void readInternals(ControlOut& c) const override {
    const LmpcStepResult& r = loop_->lastResult();
    c.estimate = r.estimate;
    c.ref_x_m = r.mpc.ref.x_m;
    c.ref_y_m = r.mpc.ref.y_m;
    c.v_ref_mps = r.mpc.v_ref_mps;
    c.qp_fallback = r.mpc.fallback;
    c.steer_offset_est_rad = loop_->lmpc().adaptation().correction().steer_offset_rad;
    // The supervisor's own flag: once a safe stop is latched, ControllerStatus reports the
    // verdict SafeStop instead of DeadReckoning, while the supervisor still judges every fix.
    c.drift_flag = r.verdict.drifted;
    // ControllerStatus carries one OdometryImplausible bit; the loop knows which channels.
    if (c.odo_faults != 0 && r.odometry_faults != 0) c.odo_faults = r.odometry_faults;
  }
  void dumpQp(std::ostream& os, int step) const override {
    dumpMpcQp(os, step, loop_->lmpc().mpc(), loop_->lastResult().mpc);
  }

 private:
  void service() {
    hal::CanFrame f;
    while (pair_.a().receive(f) == hal::kOk) {
      const auto e = lockstep_.onFrame(f, *loop_, pair_.a());
      if (e == Lockstep::Event::BadTick) throw BusError("loopback: SilTick rejected");
      if (e == Lockstep::Event::Dropped) throw BusError("loopback: more input frames in a period than lmpc-ecu holds");
      if (e == Lockstep::Event::Tick) stepAndSend(lockstep_.tick_us());
    }
  }
  void stepAndSend(std::uint64_t now_us) {
    clock_.stretchNextRead(stretch_us_);  // the step's entry read; its exit read is later
    stretch_us_ = 0;
    const app::StepOutput& out = loop_->step(now_us);
    app::sendOutputs(pair_.a(), out, *loop_);
  }

  using Lockstep = app::SilLockstep<>;
  FaultClock clock_;  // CLOCK_MONOTONIC, for the step time only; the loop's time is the simulated one
  hal::LoopbackPair<64> pair_;
  std::shared_ptr<FaultRun> fault_;
  std::unique_ptr<HostPath> path_;
  std::unique_ptr<app::ControlLoop<Dims, HostPath, MaxQpIterations>> loop_;
  Lockstep lockstep_;
  std::uint64_t stretch_us_ = 0;
  int stopped_cause_ = 0;
  app::FaultCounters stopped_counters_;
};

template <class Msg>
hal::CanFrame encodeOrThrow(const Msg& m, std::uint8_t& counter, double t_s) {
  const protocol::EncodeResult e = protocol::encode(m, counter);
  if (e.status != protocol::Status::Ok) {
    throw BusError(std::string("t = ") + std::to_string(t_s) + " s: the measurement does not fit " +
                   protocol::FrameOf<Msg>::spec.name + " (" + protocol::toString(e.status) + ")");
  }
  counter = protocol::nextCounter(counter);
  return e.frame;
}

class BusController final : public SimController {
 public:
  BusController(const RunSpec& spec, std::unique_ptr<Link> link)
      : spec_(spec), link_(std::move(link)), log_(spec.candump, spec.bus), fault_(spec.fault),
        heartbeat_every_(protocol::kHeartbeatPeriodMs / spec.period_ms) {
    app::LoopConfig loop;
    std::string error;
    if (!loopConfigForRun(spec, loop, error)) throw BusError(error);
    cfg_ = loop.mpc;
  }
  ~BusController() override {
    try {  // the ECU's last (safe-stop) frames belong to the run's log too
      link_->requestStop();
      hal::CanFrame f;
      while (link_->receive(f, 300000)) log_.write(f, link_->realtimeOf(f));
      link_->finish();
      if (fault_) link_->recordInto(*fault_);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "tools/sil: warning: stopping the ECU: %s\n", e.what());
    }
  }

  void reset(const State&, const Input&, double) override {}  // the firmware starts itself

  ControlOut step(const GnssMeasurement& gnss, const Odometry& odo, double t_s) override {
    if (fault_) {
      sendWithFaults(gnss, odo, t_s);
    } else {
      const CanInputs in = toCanInputs(gnss, odo);
      sendLogged(encodeOrThrow(in.odometry, c_odo_, t_s));
      sendLogged(encodeOrThrow(in.position, c_pos_, t_s));
      sendLogged(encodeOrThrow(in.heading, c_head_, t_s));
    }
    tick(t_s);

    ControlOut c;
    c.estimate = State::Constant(std::nan(""));  // not on the bus
    c.ref_x_m = c.ref_y_m = std::nan("");
    // ModelStatus follows every ControllerStatus: waited for, so that each step's frames are
    // logged before the next step's inputs (the candump log splits into steps at the SilTicks).
    bool steer = false, speed = false, status = false, model = false, heartbeat = k_ % heartbeat_every_ != 0;
    const std::uint64_t deadline = nowUs(CLOCK_MONOTONIC) + kReplyTimeout_us;
    hal::CanFrame f;
    while (!status || !model || !heartbeat) {
      const std::uint64_t now = nowUs(CLOCK_MONOTONIC);
      if (now >= deadline || !link_->receive(f, static_cast<std::uint32_t>(deadline - now))) {
        throw BusError("no reply from the ECU on " + spec_.bus + " within " + std::to_string(kReplyTimeout_us / 1000000) +
                       " s at step " + std::to_string(k_) + " (t = " + std::to_string(t_s) + " s); missing:" +
                       (steer ? "" : " SteeringCommand") + (speed ? "" : " SpeedCommand") +
                       (status ? "" : " ControllerStatus") + (model ? "" : " ModelStatus") +
                       (heartbeat ? "" : " Heartbeat"));
      }
      log_.write(f, link_->realtimeOf(f));
      if (f.id == protocol::kSteeringCommand.id) {
        c.u(kDelta) = decodeOrThrow<protocol::SteeringCommand>(f, rx_steer_).steer_rad;
        steer = true;
      } else if (f.id == protocol::kSpeedCommand.id) {
        c.u(kV) = decodeOrThrow<protocol::SpeedCommand>(f, rx_speed_).speed_mps;
        speed = true;
      } else if (f.id == protocol::kControllerStatus.id) {
        const protocol::ControllerStatus st = decodeOrThrow<protocol::ControllerStatus>(f, rx_status_);
        applyStatus(st, c);
        if (fault_) fault_->observeStatus(t_s, st);
        status = true;
      } else if (f.id == protocol::kModelStatus.id) {
        model = true;
      } else if (f.id == protocol::kHeartbeat.id) {
        const protocol::Heartbeat hb = decodeOrThrow<protocol::Heartbeat>(f, rx_heartbeat_);
        route_end_ = route_end_ || hb.state == protocol::EcuState::RouteComplete;
        heartbeat = true;
      }
    }
    if (!steer || !speed) {
      throw BusError("the ECU sent no command at step " + std::to_string(k_) + " (t = " + std::to_string(t_s) +
                     " s): it is not active (Standby or Fault)");
    }
    ++k_;
    c.route_end = route_end_;
    link_->readInternals(c);
    return c;
  }

  void dumpQp(std::ostream& os, int step) const override { link_->dumpQp(os, step); }
  const MpcConfig& config() const override { return cfg_; }

 private:
  void sendLogged(const hal::CanFrame& f) {
    log_.write(f, nowUs(CLOCK_REALTIME));
    link_->send(f);
  }
  // --suite faults: NaN at the sensors, then the frames through the injector. A value the
  // encoder refuses is not sent (the sensor node fails closed) and keeps its counter.
  void sendWithFaults(const GnssMeasurement& gnss, const Odometry& odo, double t_s) {
    GnssMeasurement g = gnss;
    Odometry o = odo;
    fault_->mutateSensors(t_s, g, o);
    const CanInputs in = toCanInputs(g, o);
    const FaultRun::Deliver deliver = [this](const hal::CanFrame& f) { sendLogged(f); };
    const auto put = [&](const auto& msg, std::uint8_t& counter) {
      const protocol::EncodeResult e = protocol::encode(msg, counter);
      if (e.status != protocol::Status::Ok) {
        fault_->countEncoderRefusal();
        return;
      }
      counter = protocol::nextCounter(counter);
      fault_->send(k_, e.frame, deliver);
    };
    put(in.odometry, c_odo_);
    put(in.position, c_pos_);
    put(in.heading, c_head_);
    fault_->endOfSends(k_, deliver);
  }
  // The period's end: with --suite faults a bus-off report or a slow step is set up, then the
  // SilTick with the step's simulated time (shifted by a time-jump fault) makes the ECU step.
  void tick(double t_s) {
    std::uint64_t now_us = (k_ + 1) * static_cast<std::uint64_t>(spec_.period_ms) * 1000u;
    if (fault_) {
      now_us += fault_->timeOffset_us(k_);
      if (fault_->busOffAt(k_)) link_->injectBusState(true);
      if (fault_->busRestartAt(k_)) link_->injectBusState(false);
      link_->stretchNextStep(fault_->stepStretch_us(k_));
    }
    protocol::SilTick t;
    t.sim_time_ms = static_cast<std::uint32_t>(now_us / 1000u);
    sendLogged(encodeOrThrow(t, c_tick_, t_s));
  }
  template <class Msg>
  Msg decodeOrThrow(const hal::CanFrame& f, protocol::E2eReceiver& rx) {
    const protocol::DecodeResult<Msg> r = protocol::decode<Msg>(f, rx);
    if (r.status != protocol::Status::Ok) {
      throw BusError(std::string("step ") + std::to_string(k_) + ": " + protocol::FrameOf<Msg>::spec.name +
                     " from the ECU rejected (" + protocol::toString(r.status) + ")");
    }
    return r.value;
  }

  RunSpec spec_;
  std::unique_ptr<Link> link_;
  CandumpLog log_;
  std::shared_ptr<FaultRun> fault_;
  MpcConfig cfg_;
  std::uint64_t heartbeat_every_;
  bool route_end_ = false;  // a Heartbeat said RouteComplete
  std::uint64_t k_ = 0;
  std::uint8_t c_pos_ = 0, c_head_ = 0, c_odo_ = 0, c_tick_ = 0;
  protocol::E2eReceiver rx_steer_, rx_speed_, rx_status_, rx_heartbeat_;
};

}  // namespace

std::string busUnsupported(const RunSpec& spec) {
  if (spec.bus.empty() || spec.bus == kLoopbackBus) return "";  // in-process: the loop takes any configuration
  if (!spec.tune.empty()) return "--bus: --tune is not available (the ECU has fixed weights)";
  if (spec.adapt && *spec.adapt != (spec.controller == ControllerKind::Lmpc))
    return std::string("--bus: --adapt ") + (*spec.adapt ? "on" : "off") + " is not available for " +
           toString(spec.controller) + " (the ECU adapts in lmpc only)";
  if (spec.linearization != Linearization::AlongHorizon) return "--bus: --linearization single is not available";
  return "";
}

bool makeBusController(const RunSpec& run, const Polyline& path, std::unique_ptr<SimController>& out,
                       std::string& error) {
  RunSpec spec = run;
  if (spec.bus.empty()) spec.bus = kLoopbackBus;  // the default in-process run
  error = busUnsupported(spec);
  if (!error.empty()) return false;
  if (spec.period_ms != 100 && spec.period_ms != 20) {
    error = "--period-ms: must be 100 or 20 (the compiled controller variants)";
    return false;
  }
  std::unique_ptr<Link> link;
  if (spec.bus == kLoopbackBus) {
    const FaultCase* fc = spec.fault_case.empty() ? nullptr : findFaultCase(spec.fault_case);
    if (fc && fc->kind == FaultKind::QpCap) link = std::make_unique<LoopbackLink<PaperDims, kFaultQpCap>>(spec, path);
    else if (spec.period_ms == 100) link = std::make_unique<LoopbackLink<PaperDims>>(spec, path);
    else link = std::make_unique<LoopbackLink<FastDims>>(spec, path);
  } else {
    link = std::make_unique<SocketLink>(spec, path);
  }
  out = std::make_unique<BusController>(spec, std::move(link));
  return true;
}

bool reexecWhereCanExists(const std::string& ifname, int argc, char** argv, const std::vector<std::string>& rw_dirs,
                          std::string& error) {
  if (ifname == kLoopbackBus) return true;
  hal::SocketCanBus probe;
  const hal::Status st = probe.open(ifname.c_str());
  if (st == hal::kOk) return true;
  const bool no_can = st == -EAFNOSUPPORT, no_dev = st == -ENODEV;
  if (!(no_can || no_dev) || ifname != "vcan0" || std::getenv("LMPC_SIL_IN_VM") != nullptr) {
    error = "--bus " + ifname + ": " + probe.failedStep() + " failed (" + std::strerror(-st) + ")" +
            (no_can ? "; this kernel has no SocketCAN, and only vcan0 can be had through tools/vcan-run" : "");
    return false;
  }
  // tools/vcan-run creates vcan0 here if it can, or boots its VM; the guest sees this host's files.
  setenv("LMPC_SIL_IN_VM", "1", 1);
  char exe[4096];
  const ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (n <= 0) {
    error = "--bus: cannot find this program's path";
    return false;
  }
  exe[n] = '\0';
  std::vector<std::string> args = {std::string(LMPC_SOURCE_DIR) + "/tools/vcan-run", "--timeout", "3600"};
  for (const std::string& d : rw_dirs) {
    args.push_back("--rw");
    args.push_back(d);
  }
  args.push_back("--");
  args.push_back(exe);
  for (int i = 1; i < argc; ++i) args.push_back(argv[i]);
  std::vector<char*> cargs;
  for (std::string& a : args) cargs.push_back(a.data());
  cargs.push_back(nullptr);
  std::fflush(stdout);
  execv(cargs[0], cargs.data());
  error = "--bus: cannot run " + args[0] + ": " + std::strerror(errno);
  return false;
}

bool startCandumpLog(const std::string& file, std::string& error) {
  std::ofstream os(file, std::ios::trunc);
  if (!os) {
    error = "--candump: cannot write '" + file + "'";
    return false;
  }
  return true;
}

}  // namespace lmpc::sim
