#include "sim/report.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>

namespace lmpc::sim {

std::string jsonNumber(double v, int precision) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream ss;
  ss << std::setprecision(precision) << v;
  return ss.str();
}

std::string jsonQuoted(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    o += c;
  }
  return o + "\"";
}

namespace {

std::string num(double v) { return jsonNumber(v); }
std::string quoted(const std::string& s) { return jsonQuoted(s); }

void writeMetrics(std::ostream& os, const RunMetrics& m) {
  os << "{\"mean_abs_lat_window_m\":" << num(m.mean_abs_lat_window_m)
     << ",\"max_abs_lat_m\":" << num(m.max_abs_lat_m)
     << ",\"max_abs_heading_err_deg\":" << num(m.max_abs_heading_err_deg)
     << ",\"final_abs_lat_m\":" << num(m.final_abs_lat_m) << ",\"steps\":" << m.steps
     << ",\"qp_iterations_max\":" << m.qp_iterations_max << ",\"qp_status\":{";
  bool first = true;
  for (const auto& [k, v] : m.qp_status) {
    os << (first ? "" : ",") << quoted(k) << ":" << v;
    first = false;
  }
  os << "},\"command_limit_violations\":" << m.command_limit_violations
     << ",\"false_alarms\":" << m.false_alarms << ",\"misses\":" << m.misses
     << ",\"detection_latency_steps\":"
     << (m.detection_latency_steps ? std::to_string(*m.detection_latency_steps) : "null")
     << ",\"dead_reckoning_max_s\":" << num(m.dead_reckoning_max_s)
     << ",\"safe_stop_requested\":" << (m.safe_stop_requested ? "true" : "false")
     << ",\"max_abs_lat_after_drift_m\":"
     << (m.max_abs_lat_after_drift_m ? num(*m.max_abs_lat_after_drift_m) : "null")
     << ",\"max_abs_road_err_after_drift_1s_m\":"
     << (m.max_abs_road_err_after_drift_1s_m ? num(*m.max_abs_road_err_after_drift_1s_m) : "null")
     << ",\"step_time_max_us\":" << num(m.step_time_max_us)
     << ",\"odo_fault_steps\":" << m.odo_fault_steps << ",\"odo_faults\":" << m.odo_faults
     << ",\"odo_lie_t0_s\":" << (m.odo_lie_t0_s ? num(*m.odo_lie_t0_s) : "null")
     << ",\"odo_lie_visible_s\":" << (m.odo_lie_visible_s ? num(*m.odo_lie_visible_s) : "null")
     << ",\"odo_fault_first_s\":" << (m.odo_fault_first_s ? num(*m.odo_fault_first_s) : "null")
     << ",\"max_abs_road_err_m\":" << num(m.max_abs_road_err_m)
     << ",\"max_abs_road_err_before_end_m\":" << num(m.max_abs_road_err_before_end_m)
     << ",\"progress_m\":" << num(m.progress_m)
     << ",\"laps\":" << m.laps << ",\"closed_route\":" << (m.closed_route ? "true" : "false")
     << ",\"route_length_m\":" << num(m.route_length_m)
     << ",\"route_completed\":" << (m.route_completed ? "true" : "false") << ",\"end_gap_m\":" << num(m.end_gap_m)
     << ",\"route_end_reported\":" << (m.route_end_reported ? "true" : "false")
     << ",\"left_road\":" << (m.left_road ? "true" : "false") << ",\"final_speed_mps\":" << num(m.final_speed_mps)
     << ",\"steer_offset_est_final_rad\":" << (m.steer_offset_est_final_rad ? num(*m.steer_offset_est_final_rad) : "null")
     << ",\"steer_offset_identified_s\":" << (m.steer_offset_identified_s ? num(*m.steer_offset_identified_s) : "null")
     << "}";
}

double paperFigure(const std::string& path, const std::string& ctrl, double kmh) {
  // Tables 3 and 4 of the paper, mean |e_lat| over 5-6 s in metres.
  static const std::map<std::string, std::map<int, double>> table = {
      {"dlc/mpc", {{30, 1.3283}, {40, 0.5808}, {50, 1.9742}}},
      {"dlc/lmpc", {{30, 0.0303}, {40, 0.0825}, {50, 0.0159}}},
      {"sine/mpc", {{30, 2.3486}, {40, 1.7342}, {50, 1.7095}}},
      {"sine/lmpc", {{30, 0.0557}, {40, 0.0938}, {50, 0.1903}}},
  };
  const auto it = table.find(path + "/" + (ctrl == "mpc" ? "mpc" : "lmpc"));
  if (it == table.end()) return NAN;
  const auto jt = it->second.find(static_cast<int>(std::lround(kmh)));
  return jt == it->second.end() ? NAN : jt->second;
}

}  // namespace

std::string runFileStem(const RunSpec& s) {
  std::string p = s.path;
  for (char& c : p)
    if (c == '/' || c == '.') c = '_';
  std::ostringstream ss;
  ss << p << "_" << static_cast<int>(std::lround(s.speed_kmh)) << "kmh_" << toString(s.controller) << "_"
     << toString(s.plant);
  if (s.noise) ss << "_noise_seed" << s.seed;
  return ss.str();
}

void writeJson(std::ostream& os, const std::vector<RunResult>& runs, const std::string& suite) {
  os << "{\"suite\":" << quoted(suite) << ",\"runs\":[";
  for (size_t i = 0; i < runs.size(); ++i) {
    const RunSpec& s = runs[i].spec;
    os << (i ? "," : "") << "{\"path\":" << quoted(s.path) << ",\"speed_kmh\":" << num(s.speed_kmh)
       << ",\"controller\":" << quoted(toString(s.controller)) << ",\"plant\":" << quoted(toString(s.plant))
       << ",\"ref_point\":" << quoted(toString(s.ref_point)) << ",\"drift\":" << quoted(s.drift) << ",\"odo_lie\":" << quoted(s.odo_lie) << ",\"noise\":" << (s.noise ? "true" : "false")
       << ",\"seed\":" << s.seed << ",\"period_ms\":" << s.period_ms
       << ",\"linearization\":" << quoted(s.linearization == Linearization::SinglePoint ? "single" : "ltv")
       << ",\"closed\":" << quoted(toString(s.closed)) << ",\"speed_profile\":" << quoted(toString(s.speed_profile))
       << ",\"lat_accel_max_mps2\":" << num(s.lat_accel_max_mps2) << ",\"accel_max_mps2\":" << num(s.accel_max_mps2)
       << ",\"decel_max_mps2\":" << num(s.decel_max_mps2) << ",\"laps_target\":" << num(s.laps)
       << ",\"group\":" << quoted(s.group) << ",\"road\":" << quoted(s.road_path)
       << ",\"steer_offset_rad\":" << num(s.steer_offset_rad)
       << ",\"metrics\":";
    writeMetrics(os, runs[i].metrics);
    os << "}";
  }
  os << "]}\n";
}

bool writeCsv(const std::string& file, const RunResult& run, std::string& error) {
  std::ofstream os(file);
  if (!os) {
    error = "--out: cannot write '" + file + "'";
    return false;
  }
  os << "t_s,x_true_m,y_true_m,yaw_true_rad,speed_true_mps,steer_true_rad,x_meas_m,y_meas_m,"
        "heading_meas_rad,x_est_m,y_est_m,phi_est_rad,x_ref_m,y_ref_m,cmd_speed_mps,cmd_steer_rad,"
        "e_lat_m,e_heading_rad,drift_active,drift_flag,reason,dead_reckoning_s,safe_stop,qp_status,"
        "qp_iterations,qp_fallback,step_time_us,v_ref_mps,road_err_m,progress_m,route_end,odo_faults,"
        "steer_offset_est_rad\n";
  os << std::setprecision(10);
  for (const StepLog& s : run.log) {
    os << s.t_s << ',' << s.x_true_m << ',' << s.y_true_m << ',' << s.yaw_true_rad << ',' << s.speed_true_mps
       << ',' << s.steer_true_rad << ',' << s.x_meas_m << ',' << s.y_meas_m << ',' << s.heading_meas_rad << ','
       << s.x_est_m << ',' << s.y_est_m << ',' << s.phi_est_rad << ',' << s.x_ref_m << ',' << s.y_ref_m << ','
       << s.cmd_speed_mps << ',' << s.cmd_steer_rad << ',' << s.e_lat_m << ',' << s.e_heading_rad << ','
       << s.drift_active << ',' << s.drift_flag << ',' << s.reason << ',' << s.dead_reckoning_s << ','
       << s.safe_stop << ',' << s.qp_status << ',' << s.qp_iterations << ',' << s.qp_fallback << ','
       << s.step_time_us << ',' << s.v_ref_mps << ',' << s.road_err_m << ',' << s.progress_m << ',' << s.route_end
       << ',' << s.odo_faults << ',' << s.steer_offset_est_rad << '\n';
  }
  return true;
}

void printPaperTables(std::ostream& os, const std::vector<RunResult>& runs) {
  const char* paths[] = {"dlc", "sine"};
  const char* titles[] = {"Table 3 (double-shifting curve)", "Table 4 (sine curve)"};
  const double speeds[] = {30, 40, 50};
  char buf[256];
  for (int p = 0; p < 2; ++p) {
    const char* at = !runs.empty() && runs.front().spec.ref_point == RefPoint::RearAxle ? "rear axle" : "CG";
    os << titles[p] << ": mean |e_lat| over 5-6 s [m] at the " << at
       << ", dynamic plant, drift +10 m/+10 m for 5 <= t < 6 s\n";
    std::snprintf(buf, sizeof buf, "  %-26s %9s %9s %9s %9s\n", "method", "30 km/h", "40 km/h", "50 km/h", "mean");
    os << buf;
    for (const char* ctrl : {"mpc", "lmpc", "lmpc-paper"}) {
      for (int paper = 1; paper >= 0; --paper) {
        if (paper && std::string(ctrl) == "lmpc-paper") continue;
        double v[3] = {NAN, NAN, NAN};
        for (int i = 0; i < 3; ++i) {
          if (paper) { v[i] = paperFigure(paths[p], ctrl, speeds[i]); continue; }
          for (const RunResult& r : runs)
            if (r.spec.path == paths[p] && toString(r.spec.controller) == std::string(ctrl) &&
                std::lround(r.spec.speed_kmh) == std::lround(speeds[i]))
              v[i] = r.metrics.mean_abs_lat_window_m;
        }
        if (!paper && std::isnan(v[0]) && std::isnan(v[1]) && std::isnan(v[2])) continue;
        const double mean = (v[0] + v[1] + v[2]) / 3;
        const std::string label = std::string(paper ? "paper " : "ours  ") + ctrl;
        std::snprintf(buf, sizeof buf, "  %-26s %9.4f %9.4f %9.4f %9.4f\n", label.c_str(), v[0], v[1], v[2], mean);
        os << buf;
      }
    }
    os << "\n";
  }
  os << "Per run: max |heading err| over the run, supervisor counts\n";
  printRunLines(os, runs);
}

void printRunLines(std::ostream& os, const std::vector<RunResult>& runs) {
  char buf[320];
  std::snprintf(buf, sizeof buf, "  %-6s %5s %-10s %-9s %9s %9s %9s %8s %6s %6s %8s %5s %6s %5s\n", "path", "km/h",
                "controller", "plant", "mean5-6", "max_lat", "max_hdg", "after", "f.alrm", "misses", "latency",
                "viol", "qp_max", "stop");
  os << buf;
  for (const RunResult& r : runs) {
    const RunMetrics& m = r.metrics;
    char after[32] = "-";
    if (m.max_abs_lat_after_drift_m) std::snprintf(after, sizeof after, "%.4f", *m.max_abs_lat_after_drift_m);
    std::snprintf(buf, sizeof buf, "  %-6s %5.0f %-10s %-9s %9.4f %9.4f %9.3f %8s %6d %6d %8s %5d %6d %5s\n",
                  r.spec.path.substr(0, 6).c_str(), r.spec.speed_kmh, toString(r.spec.controller),
                  toString(r.spec.plant), m.mean_abs_lat_window_m, m.max_abs_lat_m, m.max_abs_heading_err_deg,
                  after,
                  m.false_alarms, m.misses,
                  m.detection_latency_steps ? std::to_string(*m.detection_latency_steps).c_str() : "-",
                  m.command_limit_violations, m.qp_iterations_max, m.safe_stop_requested ? "yes" : "no");
    os << buf;
  }
}

}  // namespace lmpc::sim
