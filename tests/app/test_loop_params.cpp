// Every row of every parameter table (control/param_table.hpp, app/loop_params.hpp): the defaults
// pass, a value just outside the row's range (and NaN) is refused naming that row, and the rules
// between fields are refused by name; ControlLoop then stays in Fault.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "app/loop_params.hpp"
#include "loop_bench.hpp"

using namespace lmpc;
using namespace lmpc::app;
using namespace lmpc::app::test;

namespace {

// Outside the row: below min and above max by a margin the field's type can hold; for a switch
// (bool) nothing outside 0..1 can be stored, so there is nothing to refuse.
template <class Config, class Field, std::size_t N>
void everyRowRefusesOutOfRange(const params::Entry<Config> (&table)[N], Field field_of, const char* table_name) {
  for (const params::Entry<Config>& e : table) {
    LoopConfig c;
    ASSERT_TRUE(validateLoopConfig(c).ok()) << "defaults refused: " << validateLoopConfig(c).name;
    Config& sub = field_of(c);
    const double def = e.get(sub);
    EXPECT_GE(def, e.min) << table_name << "." << e.name << " default below its range";
    EXPECT_LE(def, e.max) << table_name << "." << e.name << " default above its range";
    const double margin = std::max(1.0, std::abs(e.max - e.min)) * 0.5;
    for (double bad : {e.min - margin, e.max + margin, std::numeric_limits<double>::quiet_NaN()}) {
      LoopConfig cb;
      Config& s = field_of(cb);
      e.set(s, bad);
      const double stored = e.get(s);
      if (stored >= e.min && stored <= e.max) continue;  // a bool: the value cannot be stored
      const params::Refusal r = validateLoopConfig(cb);
      ASSERT_FALSE(r.ok()) << table_name << "." << e.name << " = " << bad << " accepted";
      EXPECT_STREQ(r.table, table_name) << e.name;
      EXPECT_STREQ(r.name, e.name) << table_name << "." << e.name << " = " << bad << " refused as " << r.name;
    }
  }
}

}  // namespace

TEST(LoopParams, EveryRowOfEveryTableIsRefusedOutsideItsRange) {
  everyRowRefusesOutOfRange(params::kMpcParams, [](LoopConfig& c) -> MpcConfig& { return c.mpc; }, "mpc");
  everyRowRefusesOutOfRange(params::kSupervisorParams, [](LoopConfig& c) -> SupervisorParams& { return c.supervisor; },
                            "supervisor");
  everyRowRefusesOutOfRange(params::kAdaptationParams, [](LoopConfig& c) -> AdaptationParams& { return c.adaptation; },
                            "adaptation");
  everyRowRefusesOutOfRange(kSafetyLimitParams, [](LoopConfig& c) -> SafetyLimits& { return c.limits; }, "limits");
  everyRowRefusesOutOfRange(LoopParams<LoopConfig>::kRows, [](LoopConfig& c) -> LoopConfig& { return c; }, "loop");
}

TEST(LoopParams, RulesBetweenFieldsAreRefusedByName) {
  auto refused = [](const LoopConfig& c) { return std::string(validateLoopConfig(c).name ? validateLoopConfig(c).name : ""); };
  LoopConfig c;
  c.limits.safe_stop_decel_mps2 = c.limits.decel_max_mps2 + 1;
  EXPECT_NE(refused(c).find("safe_stop_decel_mps2"), std::string::npos) << refused(c);
  c = LoopConfig{};
  c.mpc.steer_max_rad = c.limits.steer_max_rad + Scalar(0.05);
  EXPECT_NE(refused(c).find("mpc.steer_max_rad"), std::string::npos) << refused(c);
  c = LoopConfig{};
  c.v_ref_mps = c.mpc.speed_max_mps + 1;
  EXPECT_NE(refused(c).find("v_ref_mps"), std::string::npos) << refused(c);
  c = LoopConfig{};
  c.mpc.decel_max_mps2 = c.limits.decel_max_mps2 + 1;
  EXPECT_NE(refused(c).find("mpc.decel_max_mps2"), std::string::npos) << refused(c);
}

TEST(LoopParams, ARefusedConfigurationKeepsTheLoopInFault) {
  LoopConfig c = benchConfig();
  c.mpc.wheelbase_m = -1;
  Bench b(c);
  EXPECT_FALSE(b.loop->configValid());
  ASSERT_FALSE(b.loop->configRefusal().ok());
  EXPECT_STREQ(b.loop->configRefusal().name, "wheelbase_m");
  EXPECT_STREQ(b.loop->configRefusal().table, "mpc");
  bool any_command = false, heartbeat_fault = false;
  for (int k = 0; k < 20; ++k) {
    const Decoded d = b.tick();
    any_command = any_command || d.has_steer || d.has_speed;
    if (d.has_heartbeat) heartbeat_fault = d.heartbeat.state == protocol::EcuState::Fault;
  }
  EXPECT_FALSE(any_command);
  EXPECT_TRUE(heartbeat_fault);
  Bench good;  // the bench's own configuration passes
  EXPECT_TRUE(good.loop->configValid());
  EXPECT_TRUE(good.loop->configRefusal().ok());
}

// lmpc-ecu --lockstep runs without a step budget (the harness's ticks are the clock): accepted.
TEST(LoopParams, LockstepWithoutAStepBudgetIsAccepted) {
  LoopConfig c;
  c.limits.step_budget_us = UINT32_MAX;
  EXPECT_TRUE(validateLoopConfig(c).ok()) << validateLoopConfig(c).name;
}
