// Lmpc::restart against Lmpc::reset after a safe stop at a standstill (docs/supervisor.md
// "Restart"): a restart keeps the pose carried through the stop and judges the fix against it;
// reset takes the fix as the start. The carried pose gets one chance: a second restart without an
// accepted fix in between starts from the fix.
#include <gtest/gtest.h>

#include <memory>
#include <vector>

#include "control/lmpc.hpp"
#include "path_util.hpp"

using namespace lmpc;

namespace {

using Controller = Lmpc<PaperDims>;
using Path = ReferencePath<1024>;
constexpr Scalar kAntenna_m = static_cast<Scalar>(1.585);

std::unique_ptr<Path> straight() {
  std::vector<Scalar> x, y;
  for (Scalar px = 0; px <= 300; px += 1) x.push_back(px), y.push_back(0);
  auto p = std::make_unique<Path>();
  EXPECT_EQ(test::loadPath(*p, x.data(), y.data(), static_cast<int>(x.size()), Scalar(2.6)), PathStatus::Ok);
  return p;
}

std::unique_ptr<Controller> product() {
  MpcConfig cfg = productMpcConfig();
  cfg.reference_point_m = kAntenna_m;
  return std::make_unique<Controller>(cfg);
}

Odometry still() {
  Odometry o;
  o.wheel_speed_mps = 0;
  o.yaw_rate_rps = 0;
  o.valid = true;
  return o;
}

// The car stands at the antenna pose `truth` whatever is commanded (the stop and the restart's
// first instants); the fix is `fix`. Returns the last step's result.
const LmpcStepResult& stand(Controller& c, const Path& path, const State& fix, int steps) {
  for (int i = 0; i + 1 < steps; ++i) c.step(path, fix, still(), Input::Zero(), 8, 0);
  return c.step(path, fix, still(), Input::Zero(), 8, 0);
}

Scalar offBy_m(const State& estimate, const State& truth) { return (estimate.head<2>() - truth.head<2>()).norm(); }

}  // namespace

TEST(LmpcRestart, ADriftedFixAtTheRestartIsJudgedNotTaken) {
  auto path = straight();
  const State truth(50, Scalar(0.1), 0);       // the antenna, at rest on the road
  const State drifted = truth + State(0, 4, 0);  // a fix 4 m off, still on at the restart
  auto c = product();
  c->reset(truth);
  stand(*c, *path, truth, 20);
  const LmpcStepResult& stop = stand(*c, *path, drifted, 30);
  ASSERT_TRUE(stop.verdict.safe_stop_requested);  // the budget: 3 s of rejected fixes
  auto reset_instead = std::make_unique<Controller>(*c);

  // restart: the carried pose stays the estimate, the drifted fixes are refused with the reason.
  EXPECT_TRUE(c->restart(drifted));
  const LmpcStepResult& r = stand(*c, *path, drifted, 10);
  EXPECT_LT(offBy_m(r.estimate, truth), 0.05);
  EXPECT_TRUE(r.verdict.drifted);
  EXPECT_TRUE(r.verdict.has(drift_reason::kRestartUnconfirmed));
  EXPECT_FALSE(r.verdict.safe_stop_requested);
  // The drift ends: the true fix is accepted and the reason goes.
  const LmpcStepResult& back = stand(*c, *path, truth, 1);
  EXPECT_FALSE(back.verdict.drifted);
  EXPECT_FALSE(back.verdict.has(drift_reason::kRestartUnconfirmed));
  EXPECT_LT(offBy_m(back.estimate, truth), 0.05);

  // reset: the drifted fix is the start (what every restart did before).
  reset_instead->reset(drifted);
  const LmpcStepResult& rr = stand(*reset_instead, *path, drifted, 10);
  EXPECT_FALSE(rr.verdict.drifted);
  EXPECT_NEAR(offBy_m(rr.estimate, truth), 4, 0.05);
}

TEST(LmpcRestart, TheCarriedPoseGetsOneChance) {
  auto path = straight();
  const State truth(50, 0, 0), drifted = truth + State(0, 4, 0);
  auto c = product();
  c->reset(truth);
  stand(*c, *path, truth, 20);
  ASSERT_TRUE(stand(*c, *path, drifted, 30).verdict.safe_stop_requested);
  ASSERT_TRUE(c->restart(drifted));
  // The fixes disagree with the carried pose through a whole new budget: latched again.
  ASSERT_TRUE(stand(*c, *path, drifted, 30).verdict.safe_stop_requested);
  // The second restart without an accepted fix doubts the carried pose: the fix is the start.
  EXPECT_FALSE(c->restart(drifted));
  const LmpcStepResult& r = stand(*c, *path, drifted, 5);
  EXPECT_FALSE(r.verdict.has(drift_reason::kRestartUnconfirmed));
  EXPECT_NEAR(offBy_m(r.estimate, truth), 4, 0.05);
  EXPECT_FALSE(r.verdict.safe_stop_requested);
}

TEST(LmpcRestart, WithoutAnEstimateOrARobustSupervisorARestartIsAReset) {
  auto path = straight();
  const State fix(50, 2, 0);
  auto fresh = product();
  EXPECT_FALSE(fresh->restart(fix));  // nothing carried
  EXPECT_LT(offBy_m(stand(*fresh, *path, fix, 1).estimate, fix), 1e-3);
  auto plain = product();
  plain->setSupervision(false);
  plain->reset(State(50, 0, 0));
  stand(*plain, *path, State(50, 0, 0), 5);
  EXPECT_FALSE(plain->restart(fix));
  EXPECT_LT(offBy_m(stand(*plain, *path, fix, 1).estimate, fix), 1e-3);
}

// A carried pose whose dead-reckoned error bound exceeds restart_carry_max_bound_m is no better
// than the fix: the restart starts from the fix. The same stop, the bound's limit below and
// above the pose's bound.
TEST(LmpcRestart, APoseLessCertainThanTheLimitIsNotCarried) {
  auto path = straight();
  const State truth(50, 0, 0), drifted = truth + State(0, 4, 0);
  Scalar bound_m = 0;
  for (const bool tight : {true, false}) {
    MpcConfig cfg = productMpcConfig();
    cfg.reference_point_m = kAntenna_m;
    SupervisorParams sp;
    auto c = std::make_unique<Controller>(cfg, sp);
    c->reset(truth);
    stand(*c, *path, truth, 20);
    ASSERT_TRUE(stand(*c, *path, drifted, 30).verdict.safe_stop_requested);
    bound_m = c->supervisor().robust().positionBound_m();
    ASSERT_GT(bound_m, 0);  // dead reckoning: a bound
    // The limit just below or just above this pose's bound.
    sp.restart_carry_max_bound_m = tight ? bound_m * Scalar(0.99) : bound_m * Scalar(1.01);
    auto d = std::make_unique<Controller>(cfg, sp);
    d->reset(truth);
    stand(*d, *path, truth, 20);
    ASSERT_TRUE(stand(*d, *path, drifted, 30).verdict.safe_stop_requested);
    EXPECT_EQ(d->restart(drifted), !tight);
    const LmpcStepResult& r = stand(*d, *path, drifted, 3);
    EXPECT_NEAR(offBy_m(r.estimate, truth), tight ? 4 : 0, 0.05);
  }
}
