// lmpc-ecu --report (app/ecu_report.hpp): what the writer puts in a line the reader gives back,
// for every counter and every safe-stop cause; the human-readable stderr lines are no events (a
// program that reads the report cannot be broken by a changed fprintf); bad values are refused.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "app/ecu_report.hpp"

namespace lmpc::app {
namespace {

std::vector<std::string> linesOf(std::FILE* f) {
  std::rewind(f);
  std::vector<std::string> out;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, f) != nullptr) out.emplace_back(buf);
  return out;
}

FaultCounters distinctFaults(std::uint32_t base) {
  FaultCounters c;
  std::uint32_t v = base;
  for (const FaultCounterField& f : kFaultCounterFields) c.*f.member = v++;
  return c;
}

TEST(EcuReport, EveryCounterAndCauseRoundTrips) {
  for (int cause = 0; cause < kSafeStopCauses; ++cause) {
    std::FILE* f = std::tmpfile();
    ASSERT_NE(f, nullptr);
    const FaultCounters faults = distinctFaults(1000u * static_cast<std::uint32_t>(cause) + 1u);
    hal::CanCounters can;
    std::uint32_t v = 4000000000u;
    for (const CanCounterField& x : kCanCounterFields) can.*x.member = v++;
    writeReadyReport(f, true, ControllerMode::LmpcPaper, 20);
    writeStopReport(f, static_cast<SafeStopCause>(cause), faults);
    writeExitReport(f, 6, faults, can, 7, UINT32_MAX);
    const std::vector<std::string> lines = linesOf(f);
    std::fclose(f);
    ASSERT_EQ(lines.size(), 3u);

    const ReportEvent ready = readReportLine(lines[0].c_str());
    EXPECT_TRUE(ready.ok);
    EXPECT_EQ(ready.kind, ReportEvent::Kind::Ready);

    const ReportEvent stop = readReportLine(lines[1].c_str());
    ASSERT_TRUE(stop.ok) << lines[1];
    EXPECT_EQ(stop.kind, ReportEvent::Kind::Stop);
    EXPECT_EQ(static_cast<int>(stop.cause), cause);
    std::string name = toString(static_cast<SafeStopCause>(cause));
    for (char& ch : name) ch = ch == ' ' ? '_' : ch;
    EXPECT_NE(lines[1].find(" safe_stop_cause_name=" + name + " "), std::string::npos) << lines[1];
    for (const FaultCounterField& x : kFaultCounterFields) EXPECT_EQ(stop.faults.*x.member, faults.*x.member) << x.name;

    const ReportEvent exit = readReportLine(lines[2].c_str());
    ASSERT_TRUE(exit.ok) << lines[2];
    EXPECT_EQ(exit.kind, ReportEvent::Kind::Exit);
    EXPECT_EQ(exit.code, 6);
    for (const FaultCounterField& x : kFaultCounterFields) EXPECT_EQ(exit.faults.*x.member, faults.*x.member) << x.name;
    for (const CanCounterField& x : kCanCounterFields) EXPECT_EQ(exit.can.*x.member, can.*x.member) << x.name;
    EXPECT_EQ(exit.bad_ticks, 7u);
    EXPECT_EQ(exit.frames_dropped, UINT32_MAX);
  }
}

// The lines lmpc-ecu writes for people carry the same numbers; none of them is an event, so the
// SIL (which reads only the report) never depends on their wording.
TEST(EcuReport, HumanReadableLinesAreNoEvents) {
  const char* stderr_lines[] = {
      "lmpc-ecu: safe-stop cause: 3 (step_failed)\n",
      "lmpc-ecu: faults before stop: unknown_id 0 wrong_length 0 bad_crc 4\n",
      "lmpc-ecu: can: tx_ok 5 tx_dropped 0 rx_ok 9 rx_overflow 0 error_frames 1 bus_off 1\n",
      "lmpc-ecu: lockstep on vcan0, controller lmpc, period 100 ms\n",
      "safe_stop_cause=3 fault.bad_crc=4\n",  // no event= first
  };
  for (const char* l : stderr_lines) {
    const ReportEvent e = readReportLine(l);
    EXPECT_FALSE(e.ok) << l;
    EXPECT_EQ(e.kind, ReportEvent::Kind::Unknown) << l;
  }
}

TEST(EcuReport, BadValuesAreRefusedUnknownKeysSkipped) {
  EXPECT_FALSE(readReportLine("event=stop safe_stop_cause=99").ok);  // no such cause
  EXPECT_FALSE(readReportLine("event=stop safe_stop_cause=-1").ok);
  EXPECT_FALSE(readReportLine("event=exit fault.bad_crc=-1").ok);
  EXPECT_FALSE(readReportLine("event=exit fault.bad_crc=4294967296").ok);  // beyond uint32
  EXPECT_FALSE(readReportLine("event=exit can.tx_ok=12x").ok);
  EXPECT_FALSE(readReportLine("event=exit code=1 garbage").ok);  // a bare word
  EXPECT_FALSE(readReportLine("event=reboot code=0").ok);        // no such event
  const ReportEvent e = readReportLine("event=exit code=0 newer.key=anything fault.bad_crc=4 ");
  EXPECT_TRUE(e.ok);
  EXPECT_EQ(e.faults.bad_crc, 4u);
}

}  // namespace
}  // namespace lmpc::app
