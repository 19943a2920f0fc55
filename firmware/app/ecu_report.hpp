// lmpc-ecu --report PATH: the machine-readable record of a run (docs/app.md, "Report"). One line
// per event, written and flushed as it happens, "event=NAME" first, then space-separated
// key=value pairs; keys and values never contain spaces. The human-readable stderr lines are
// for people and may change; a program that needs to know what lmpc-ecu did reads this.
//
//   event=ready mode=lockstep|periodic controller=lmpc period_ms=100
//   event=stop safe_stop_cause=N safe_stop_cause_name=NAME fault.NAME=V ...  (lockstep: SIGTERM,
//         before the last safe-stop set; the counters of the run until then)
//   event=exit code=RC fault.NAME=V ... can.NAME=V ... lockstep.bad_ticks=V lockstep.frames_dropped=V
//
// The reader below is the one parser of this format (tools/sim's SIL over a real bus uses it).
// Host-only (stdio): lmpc-ecu and the SIL tools, never the bare-metal image.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "app/control_loop.hpp"
#include "app/fault_counters.hpp"
#include "hal/can_bus.hpp"

namespace lmpc::app {

struct CanCounterField {
  const char* name;
  std::uint32_t hal::CanCounters::*member;
};
inline constexpr CanCounterField kCanCounterFields[] = {
    {"tx_ok", &hal::CanCounters::tx_ok},         {"tx_dropped", &hal::CanCounters::tx_dropped},
    {"rx_ok", &hal::CanCounters::rx_ok},         {"rx_overflow", &hal::CanCounters::rx_overflow},
    {"error_frames", &hal::CanCounters::error_frames}, {"bus_off", &hal::CanCounters::bus_off},
};

inline void writeReportCounters(std::FILE* f, const FaultCounters& c) {
  for (const FaultCounterField& x : kFaultCounterFields) std::fprintf(f, " fault.%s=%u", x.name, c.*x.member);
}

inline void writeReadyReport(std::FILE* f, bool lockstep, ControllerMode mode, int period_ms) {
  if (f == nullptr) return;
  std::fprintf(f, "event=ready mode=%s controller=%s period_ms=%d\n", lockstep ? "lockstep" : "periodic",
               toString(mode), period_ms);
  std::fflush(f);
}

// A value of the report: text as it is, a blank as '_' (values never contain spaces).
inline void writeReportWord(std::FILE* f, const char* text) {
  for (const char* p = text; *p != '\0'; ++p) std::fputc(*p == ' ' ? '_' : *p, f);
}

inline void writeStopReport(std::FILE* f, SafeStopCause cause, const FaultCounters& c) {
  if (f == nullptr) return;
  std::fprintf(f, "event=stop safe_stop_cause=%d safe_stop_cause_name=", static_cast<int>(cause));
  writeReportWord(f, toString(cause));
  writeReportCounters(f, c);
  std::fputc('\n', f);
  std::fflush(f);
}

inline void writeExitReport(std::FILE* f, int code, const FaultCounters& c, const hal::CanCounters& can,
                            std::uint32_t bad_ticks, std::uint32_t frames_dropped) {
  if (f == nullptr) return;
  std::fprintf(f, "event=exit code=%d", code);
  writeReportCounters(f, c);
  for (const CanCounterField& x : kCanCounterFields) std::fprintf(f, " can.%s=%u", x.name, can.*x.member);
  std::fprintf(f, " lockstep.bad_ticks=%u lockstep.frames_dropped=%u\n", bad_ticks, frames_dropped);
  std::fflush(f);
}

// One event as read back. Keys the reader does not know are skipped (a newer writer may add
// some); a value that is not a whole number in range leaves the line unread (ok false).
struct ReportEvent {
  enum class Kind { Unknown, Ready, Stop, Exit } kind = Kind::Unknown;
  bool ok = false;
  int code = 0;                                  // exit
  SafeStopCause cause = SafeStopCause::None;     // stop
  FaultCounters faults;                          // stop, exit
  hal::CanCounters can;                          // exit
  std::uint32_t bad_ticks = 0, frames_dropped = 0;  // exit
};

namespace report_detail {
inline bool number(const char* v, std::size_t n, long long lo, long long hi, long long& out) {
  if (n == 0 || n > 20) return false;
  char buf[24];
  std::memcpy(buf, v, n);
  buf[n] = '\0';
  char* end = nullptr;
  const long long x = std::strtoll(buf, &end, 10);
  if (end != buf + n || x < lo || x > hi) return false;
  out = x;
  return true;
}
inline bool is(const char* k, std::size_t n, const char* name) {
  return std::strlen(name) == n && std::strncmp(k, name, n) == 0;
}
inline bool field(ReportEvent& e, const char* k, std::size_t kn, const char* v, std::size_t vn) {
  long long x = 0;
  if (is(k, kn, "event")) {
    if (is(v, vn, "ready")) e.kind = ReportEvent::Kind::Ready;
    else if (is(v, vn, "stop")) e.kind = ReportEvent::Kind::Stop;
    else if (is(v, vn, "exit")) e.kind = ReportEvent::Kind::Exit;
    return true;
  }
  if (is(k, kn, "code")) {
    if (!number(v, vn, -255, 255, x)) return false;
    e.code = static_cast<int>(x);
    return true;
  }
  if (is(k, kn, "safe_stop_cause")) {
    if (!number(v, vn, 0, kSafeStopCauses - 1, x)) return false;
    e.cause = static_cast<SafeStopCause>(x);
    return true;
  }
  std::uint32_t* target = nullptr;
  for (const FaultCounterField& f : kFaultCounterFields)
    if (kn > 6 && std::strncmp(k, "fault.", 6) == 0 && is(k + 6, kn - 6, f.name)) target = &(e.faults.*f.member);
  for (const CanCounterField& f : kCanCounterFields)
    if (kn > 4 && std::strncmp(k, "can.", 4) == 0 && is(k + 4, kn - 4, f.name)) target = &(e.can.*f.member);
  if (is(k, kn, "lockstep.bad_ticks")) target = &e.bad_ticks;
  if (is(k, kn, "lockstep.frames_dropped")) target = &e.frames_dropped;
  if (target == nullptr) return true;  // not ours to read
  if (!number(v, vn, 0, UINT32_MAX, x)) return false;
  *target = static_cast<std::uint32_t>(x);
  return true;
}
}  // namespace report_detail

// Reads one line (without or with its '\n'). A line that does not start with "event=" is not
// an event (Kind::Unknown, ok false).
inline ReportEvent readReportLine(const char* line) {
  ReportEvent e;
  if (std::strncmp(line, "event=", 6) != 0) return e;
  const char* p = line;
  bool good = true;
  while (*p != '\0' && *p != '\n') {
    while (*p == ' ') ++p;
    const char* k = p;
    while (*p != '\0' && *p != '\n' && *p != ' ' && *p != '=') ++p;
    if (*p != '=') {
      good = good && p == k;  // a bare word is malformed; trailing blanks are not
      continue;
    }
    const std::size_t kn = static_cast<std::size_t>(p - k);
    const char* v = ++p;
    while (*p != '\0' && *p != '\n' && *p != ' ') ++p;
    good = report_detail::field(e, k, kn, v, static_cast<std::size_t>(p - v)) && good;
  }
  e.ok = good && e.kind != ReportEvent::Kind::Unknown;
  return e;
}

}  // namespace lmpc::app
