#include "sim/drift.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

namespace lmpc::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

double wrap(double a_rad) {
  a_rad = std::fmod(a_rad, 2.0 * kPi);
  if (a_rad > kPi) a_rad -= 2.0 * kPi;
  if (a_rad <= -kPi) a_rad += 2.0 * kPi;
  return a_rad;
}

// SplitMix64 finalizer: decorrelates the per-item seeds derived from one user seed.
std::uint64_t mixSeed(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char ch : s) {
    if (ch == sep) {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += ch;
    }
  }
  out.push_back(cur);
  return out;
}

struct FieldSpec {
  const char* name;
  bool allow_inf;
};

struct ShapeSpec {
  const char* keyword;
  DriftShape shape;
  const char* usage;
  std::size_t min_fields;  // after the keyword
  std::size_t max_fields;
  FieldSpec fields[5];
};

// Grammar as data: one row per shape, fields in command-line order.
const ShapeSpec kShapes[] = {
    {"step", DriftShape::Step, "step:T0:T1:DX_M:DY_M[:DPHI_DEG]", 4, 5,
     {{"T0", false}, {"T1", true}, {"DX_M", false}, {"DY_M", false}, {"DPHI_DEG", false}}},
    {"ramp", DriftShape::Ramp, "ramp:T0:T1:VX_MPS:VY_MPS", 4, 4,
     {{"T0", false}, {"T1", true}, {"VX_MPS", false}, {"VY_MPS", false}, {"", false}}},
    {"walk", DriftShape::Walk, "walk:T0:T1:SIGMA_M", 3, 3,
     {{"T0", false}, {"T1", true}, {"SIGMA_M", false}, {"", false}, {"", false}}},
    {"outlier", DriftShape::Outlier, "outlier:T0:T1:PROB:MAG_M", 4, 4,
     {{"T0", false}, {"T1", true}, {"PROB", false}, {"MAG_M", false}, {"", false}}},
    {"heading", DriftShape::Heading, "heading:T0:T1:DPHI_DEG", 3, 3,
     {{"T0", false}, {"T1", true}, {"DPHI_DEG", false}, {"", false}, {"", false}}},
};

bool parseNumber(const std::string& text, bool allow_inf, double& out) {
  if (text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  out = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || errno == ERANGE) return false;
  if (std::isnan(out)) return false;
  if (std::isinf(out)) return allow_inf && out > 0;
  return true;
}

// Returns an empty string on success, otherwise the reason (without the item prefix).
std::string parseItem(const std::string& item, DriftSegment& seg) {
  const std::vector<std::string> parts = split(item, ':');
  const std::string keyword = trim(parts[0]);
  const ShapeSpec* shape = nullptr;
  for (const ShapeSpec& s : kShapes)
    if (keyword == s.keyword) shape = &s;
  if (shape == nullptr) {
    if (keyword == "none") return "'none' cannot be combined with other drift items";
    return "unknown drift shape '" + keyword + "' (expected none, step, ramp, walk, outlier or heading)";
  }
  const std::size_t n = parts.size() - 1;
  if (n < shape->min_fields || n > shape->max_fields) {
    std::ostringstream os;
    os << "'" << shape->keyword << "' expects " << shape->usage << ", got " << n << " field"
       << (n == 1 ? "" : "s");
    return os.str();
  }
  double v[5] = {0, 0, 0, 0, 0};
  for (std::size_t i = 0; i < n; ++i) {
    const std::string text = trim(parts[i + 1]);
    if (!parseNumber(text, shape->fields[i].allow_inf, v[i]))
      return std::string("field ") + shape->fields[i].name + " is not a finite number: '" + text + "'";
  }
  seg = DriftSegment{};
  seg.shape = shape->shape;
  seg.t0_s = v[0];
  seg.t1_s = v[1];
  if (!(seg.t1_s > seg.t0_s)) {
    std::ostringstream os;
    os << "T1 (" << parts[2] << ") must be greater than T0 (" << parts[1] << ")";
    return os.str();
  }
  switch (seg.shape) {
    case DriftShape::Step:
      seg.dx_m = v[2];
      seg.dy_m = v[3];
      seg.dheading_rad = v[4] * kDegToRad;
      break;
    case DriftShape::Ramp:
      seg.vx_mps = v[2];
      seg.vy_mps = v[3];
      break;
    case DriftShape::Walk:
      if (v[2] < 0) return "SIGMA_M must be >= 0, got " + trim(parts[3]);
      seg.sigma_m = v[2];
      break;
    case DriftShape::Outlier:
      if (v[2] < 0 || v[2] > 1) return "PROB must be in [0, 1], got " + trim(parts[3]);
      if (v[3] < 0) return "MAG_M must be >= 0, got " + trim(parts[4]);
      seg.probability = v[2];
      seg.magnitude_m = v[3];
      break;
    case DriftShape::Heading:
      seg.dheading_rad = v[2] * kDegToRad;
      break;
  }
  return "";
}

}  // namespace

DriftParseResult parseDriftSpec(const std::string& spec) {
  DriftParseResult res;
  const std::string whole = trim(spec);
  if (whole.empty()) {
    res.error = "empty drift spec (use 'none' for no drift)";
    return res;
  }
  if (whole == "none") {
    res.ok = true;
    return res;
  }
  const std::vector<std::string> items = split(whole, ',');
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::string item = trim(items[i]);
    std::ostringstream prefix;
    prefix << "drift item " << (i + 1) << " '" << item << "': ";
    if (item.empty()) {
      res.error = prefix.str() + "empty item (stray comma?)";
      res.segments.clear();
      return res;
    }
    DriftSegment seg;
    const std::string why = parseItem(item, seg);
    if (!why.empty()) {
      res.error = prefix.str() + why;
      res.segments.clear();
      return res;
    }
    res.segments.push_back(seg);
  }
  res.ok = true;
  return res;
}

double DriftOffset::position_m() const { return std::hypot(dx_m, dy_m); }

MeasurementClass classifyMeasurementError(double position_error_m, double heading_error_rad) {
  const double pos_m = std::fabs(position_error_m);
  const double head_rad = std::fabs(wrap(heading_error_rad));
  if (pos_m > 1.0 || head_rad > 5.0 * kDegToRad) return MeasurementClass::Drifted;
  if (pos_m <= 0.5 && head_rad <= 2.0 * kDegToRad) return MeasurementClass::Clean;
  return MeasurementClass::Ambiguous;
}

DriftInjector::DriftInjector(const std::string& spec, std::uint64_t seed) {
  DriftParseResult parsed = parseDriftSpec(spec);
  ok_ = parsed.ok;
  error_ = parsed.error;
  segments_ = parsed.segments;
  for (std::size_t i = 0; i < segments_.size(); ++i)
    states_.push_back({segments_[i], std::mt19937_64(mixSeed(seed ^ mixSeed(i))), 0.0, 0.0});
}

bool DriftInjector::active(double t_s) const {
  for (const DriftSegment& seg : segments_)
    if (seg.contains(t_s)) return true;
  return false;
}

void DriftInjector::apply(double t_s, GnssMeasurement& gnss) {
  offset_ = DriftOffset{};
  if (!ok_) return;
  for (SegmentState& st : states_) {
    const DriftSegment& seg = st.seg;
    if (!seg.contains(t_s)) {
      st.walk_x_m = st.walk_y_m = 0.0;  // a walk starts from zero each time its window opens
      continue;
    }
    switch (seg.shape) {
      case DriftShape::Step:
        offset_.dx_m += seg.dx_m;
        offset_.dy_m += seg.dy_m;
        offset_.dheading_rad += seg.dheading_rad;
        break;
      case DriftShape::Ramp:
        offset_.dx_m += seg.vx_mps * (t_s - seg.t0_s);
        offset_.dy_m += seg.vy_mps * (t_s - seg.t0_s);
        break;
      case DriftShape::Walk:
        st.walk_x_m += seg.sigma_m * standardNormal(st.rng);
        st.walk_y_m += seg.sigma_m * standardNormal(st.rng);
        offset_.dx_m += st.walk_x_m;
        offset_.dy_m += st.walk_y_m;
        break;
      case DriftShape::Outlier: {
        // Both draws every step, so the jump directions do not depend on earlier outcomes.
        const double u = uniform01(st.rng);
        const double dir_rad = 2.0 * kPi * uniform01(st.rng);
        if (u < seg.probability) {
          offset_.dx_m += seg.magnitude_m * std::cos(dir_rad);
          offset_.dy_m += seg.magnitude_m * std::sin(dir_rad);
        }
        break;
      }
      case DriftShape::Heading:
        offset_.dheading_rad += seg.dheading_rad;
        break;
    }
  }
  gnss.x_m += offset_.dx_m;
  gnss.y_m += offset_.dy_m;
  gnss.heading_rad = wrap(gnss.heading_rad + offset_.dheading_rad);
}

}  // namespace lmpc::sim
