#include "sim/controllers.hpp"

#include <iomanip>

#include "control/ltv_mpc.hpp"

namespace lmpc::sim {

namespace {

template <class Derived>
void writeMatrix(std::ostream& os, const Eigen::MatrixBase<Derived>& m) {
  os << '[';
  for (int i = 0; i < m.rows(); ++i) {
    os << (i ? ",[" : "[");
    for (int j = 0; j < m.cols(); ++j) os << (j ? "," : "") << static_cast<double>(m(i, j));
    os << ']';
  }
  os << ']';
}

template <class Derived>
void writeVector(std::ostream& os, const Eigen::MatrixBase<Derived>& v) {
  os << '[';
  for (int i = 0; i < v.size(); ++i) os << (i ? "," : "") << static_cast<double>(v(i));
  os << ']';
}

template <class Mpc>
void dumpMpcQp(std::ostream& os, int step, const Mpc& mpc, const MpcStepResult& r) {
  const auto& p = mpc.problem();
  const auto& s = mpc.solver();
  os << std::setprecision(17) << "{\"step\":" << step << ",\"H\":";
  writeMatrix(os, p.H);
  os << ",\"f\":";
  writeVector(os, p.f);
  os << ",\"A\":";
  writeMatrix(os, p.A);
  os << ",\"lbA\":";
  writeVector(os, p.lbA);
  os << ",\"ubA\":";
  writeVector(os, p.ubA);
  os << ",\"lb\":";
  writeVector(os, p.lb);
  os << ",\"ub\":";
  writeVector(os, p.ub);
  os << ",\"x\":";
  writeVector(os, s.x());
  os << ",\"y_bounds\":";
  writeVector(os, s.yBounds());
  os << ",\"y_rows\":";
  writeVector(os, s.yRows());
  os << ",\"status\":\"" << toString(r.status) << "\",\"iterations\":" << r.iterations << "}\n";
}

template <class Dims>
class MpcController final : public SimController {
 public:
  MpcController(const MpcConfig& cfg, std::unique_ptr<HostPath> path) : mpc_(cfg), path_(std::move(path)) {}

  void reset(const State&, const Input& u_start, double v_ref_mps) override {
    mpc_.reset();
    u_prev_ = u_start;
    v_ref_ = v_ref_mps;
  }

  ControlOut step(const GnssMeasurement& gnss, const Odometry&, double) override {
    const State chi(gnss.x_m, gnss.y_m, gnss.heading_rad);
    last_ = mpc_.step(*path_, chi, u_prev_, v_ref_);
    u_prev_ = last_.u;
    ControlOut o;
    o.u = last_.u;
    o.estimate = chi;
    o.ref_x_m = last_.ref.x_m;
    o.ref_y_m = last_.ref.y_m;
    o.qp_status = last_.status;
    o.qp_iterations = last_.iterations;
    o.qp_fallback = last_.fallback;
    return o;
  }

  void dumpQp(std::ostream& os, int step) const override { dumpMpcQp(os, step, mpc_, last_); }
  const MpcConfig& config() const override { return mpc_.config(); }

 private:
  LtvMpc<Dims> mpc_;
  std::unique_ptr<HostPath> path_;
  Input u_prev_ = Input::Zero();
  double v_ref_ = 0;
  MpcStepResult last_;
};

template <class Dims>
std::unique_ptr<SimController> makeFor(const RunSpec& spec, const MpcConfig& cfg, std::unique_ptr<HostPath> path) {
  switch (spec.controller) {
    case ControllerKind::Mpc: return std::make_unique<MpcController<Dims>>(cfg, std::move(path));
    case ControllerKind::Lmpc:
    case ControllerKind::LmpcPaper: break;
  }
  return nullptr;
}

}  // namespace

bool makeController(const RunSpec& spec, const Polyline& poly, std::unique_ptr<SimController>& out,
                    std::string& error) {
  auto path = std::make_unique<HostPath>();
  MpcConfig cfg;
  cfg.linearization = spec.linearization;
  const PathStatus ps = path->load(poly.x_m.data(), poly.y_m.data(), static_cast<int>(poly.x_m.size()), cfg.wheelbase_m);
  if (ps != PathStatus::Ok) {
    error = std::string("--path: ") + toString(ps);
    return false;
  }
  if (spec.period_ms == 100) out = makeFor<PaperDims>(spec, cfg, std::move(path));
  else if (spec.period_ms == 20) out = makeFor<FastDims>(spec, cfg, std::move(path));
  else {
    error = "--period-ms: must be 100 or 20 (the compiled controller variants)";
    return false;
  }
  if (!out) {
    error = std::string("--controller: '") + toString(spec.controller) + "' is not available";
    return false;
  }
  return true;
}

}  // namespace lmpc::sim
