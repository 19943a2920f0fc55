// Parameters as data: one table per config struct (name, unit, inclusive range, meaning) from
// which both the validator (check(), used by app::validateLoopConfig at start-up) and the
// reference docs/parameters.md (tools/params, `lmpc_params --markdown`) are produced. A new field
// without a row fails tests/tools/check_param_tables.py; a value outside its row is refused by name.
#pragma once

#include <cstddef>
#include <limits>
#include <type_traits>

#include "control/drift_supervisor_params.hpp"
#include "control/model_adaptation.hpp"
#include "control/mpc_config.hpp"

namespace lmpc::params {

template <class Config>
struct Entry {
  const char* name;  // the field's name in the struct
  const char* unit;  // "-" for a ratio, a count or a switch
  double min, max;   // inclusive; a switch is 0..1, an enum 0..(count - 1)
  double (*get)(const Config&);
  void (*set)(Config&, double);  // for the tests and tools: the value cast to the field's type
  const char* meaning;
};

// Nothing refused: name == nullptr.
struct Refusal {
  const char* table = nullptr;  // "mpc", "supervisor", "adaptation", "limits", "loop"
  const char* name = nullptr;   // the field, or the rule between fields
  const char* unit = "";
  double value = 0, min = 0, max = 0;
  bool ok() const { return name == nullptr; }
};

// The first entry of the table whose value is outside its range (NaN is outside every range).
template <class Config, std::size_t N>
Refusal check(const Config& c, const Entry<Config> (&table)[N], const char* table_name) {
  for (const Entry<Config>& e : table) {
    const double v = e.get(c);
    if (!(v >= e.min && v <= e.max)) return Refusal{table_name, e.name, e.unit, v, e.min, e.max};
  }
  return Refusal{};
}

// A field's value as a number and back: a switch is 0 or 1, an enum its underlying value.
template <class T>
constexpr double toNumber(T v) {
  if constexpr (std::is_enum_v<T>) return static_cast<double>(static_cast<std::underlying_type_t<T>>(v));
  else return static_cast<double>(v);
}
template <class T>
constexpr T fromNumber(double v) {
  if constexpr (std::is_enum_v<T>) return static_cast<T>(fromNumber<std::underlying_type_t<T>>(v));
  else if constexpr (std::is_same_v<T, bool>) return v != 0;
  else if constexpr (std::is_integral_v<T>)  // what the type cannot hold becomes its maximum (never NaN-cast)
    return v >= static_cast<double>(std::numeric_limits<T>::lowest()) && v <= static_cast<double>(std::numeric_limits<T>::max())
               ? static_cast<T>(v)
               : std::numeric_limits<T>::max();
  else return static_cast<T>(v);
}

#define LMPC_PARAM(C, field, unit, lo, hi, meaning)                                                   \
  ::lmpc::params::Entry<C> {                                                                                      \
    #field, unit, lo, hi, [](const C& c) { return ::lmpc::params::toNumber(c.field); },                             \
        [](C& c, double v) { c.field = ::lmpc::params::fromNumber<decltype(C::field)>(v); }, meaning                 \
  }

inline constexpr Entry<MpcConfig> kMpcParams[] = {
    LMPC_PARAM(MpcConfig, wheelbase_m, "m", 1, 6, "wheelbase of the kinematic model"),
    LMPC_PARAM(MpcConfig, q_x, "-", 0, 1e4, "weight of the x error (Table 2)"),
    LMPC_PARAM(MpcConfig, q_y, "-", 0, 1e4, "weight of the y error"),
    LMPC_PARAM(MpcConfig, q_phi, "-", 0, 1e4, "weight of the heading error"),
    LMPC_PARAM(MpcConfig, r_dv, "-", 1e-6, 1e4, "weight of the speed increment (> 0: H positive definite)"),
    LMPC_PARAM(MpcConfig, r_ddelta, "-", 1e-6, 1e4, "weight of the steering increment (> 0)"),
    LMPC_PARAM(MpcConfig, steer_max_rad, "rad", 0.01, 1, "road-wheel angle bound (eq. 36)"),
    LMPC_PARAM(MpcConfig, speed_min_mps, "m/s", -20, 0, "lowest speed command"),
    LMPC_PARAM(MpcConfig, speed_max_mps, "m/s", 0.1, 80, "highest speed command"),
    LMPC_PARAM(MpcConfig, accel_max_mps2, "m/s^2", 0.01, 10, "speed increment bound per second, up"),
    LMPC_PARAM(MpcConfig, decel_max_mps2, "m/s^2", 0.01, 10, "speed increment bound per second, down"),
    LMPC_PARAM(MpcConfig, steer_rate_max_rps, "rad/s", 0.01, 10, "steering increment bound per second"),
    LMPC_PARAM(MpcConfig, linearization, "-", 0, 1, "0: along the horizon (LTV), 1: the paper's single point"),
    LMPC_PARAM(MpcConfig, discretization, "-", 0, 1, "0: Euler (eq. 9), 1: midpoint positions"),
    LMPC_PARAM(MpcConfig, delay_compensation_s, "s", 0, 0.3, "pose predicted this far ahead"),
    LMPC_PARAM(MpcConfig, model_steer_lag, "-", 0, 1, "predict through the steering lag"),
    LMPC_PARAM(MpcConfig, model_yaw_lag, "-", 0, 1, "predict through the yaw-rate lag"),
    LMPC_PARAM(MpcConfig, model_speed_lag, "-", 0, 1, "predict through the speed-loop lag"),
    LMPC_PARAM(MpcConfig, qp_absolute_inputs, "-", 0, 1, "solve the QP in scaled absolute inputs"),
    LMPC_PARAM(MpcConfig, reference_point_m, "m", 0, 10, "GNSS antenna ahead of the rear axle"),
    LMPC_PARAM(MpcConfig, search_window_segments, "-", 1, 100000, "half-width of the nearest-point search"),
};

inline constexpr Entry<AdaptationParams> kAdaptationParams[] = {
    LMPC_PARAM(AdaptationParams, enabled, "-", 0, 1, "online model correction"),
    LMPC_PARAM(AdaptationParams, forgetting_time_s, "s", 1, 600, "memory of the least-squares sums"),
    LMPC_PARAM(AdaptationParams, min_speed_mps, "m/s", 0, 20, "slip and yaw-lag samples above this speed"),
    LMPC_PARAM(AdaptationParams, min_lat_accel_mps2, "m/s^2", 0, 5, "slip and understeer samples above this"),
    LMPC_PARAM(AdaptationParams, understeer, "-", 0, 1, "identify the understeer gradient"),
    LMPC_PARAM(AdaptationParams, understeer_max_s2pm, "s^2/m", 0, 0.05, "bound on K"),
    LMPC_PARAM(AdaptationParams, slip_gain_max_s2pm, "s^2/m", 0, 0.1, "bound on k_beta"),
    LMPC_PARAM(AdaptationParams, prior_weight, "-", 0, 1e4, "pseudo-samples pulling slip and K to 0"),
    LMPC_PARAM(AdaptationParams, steer_lag, "-", 0, 1, "identify the steering lag"),
    LMPC_PARAM(AdaptationParams, steer_lag_max_s, "s", 0.01, 2, "bound on the steering lag"),
    LMPC_PARAM(AdaptationParams, steer_lag_min_error_rad, "rad", 0, 0.1, "smaller command errors are skipped"),
    LMPC_PARAM(AdaptationParams, steer_lag_prior_weight, "-", 0, 1e4, "pseudo-samples saying no steering lag"),
    LMPC_PARAM(AdaptationParams, yaw_lag, "-", 0, 1, "identify the yaw-response lag"),
    LMPC_PARAM(AdaptationParams, yaw_lag_max_s, "s", 0.01, 2, "bound on the yaw lag"),
    LMPC_PARAM(AdaptationParams, yaw_lag_min_error_rps, "rad/s", 0, 0.5, "smaller yaw-rate errors are skipped"),
    LMPC_PARAM(AdaptationParams, yaw_lag_prior_weight, "-", 0, 1e4, "pseudo-samples saying no yaw lag"),
    LMPC_PARAM(AdaptationParams, steady_state_filter_s, "s", 0, 10, "low-pass of the understeer / offset signals"),
    LMPC_PARAM(AdaptationParams, steer_offset, "-", 0, 1, "identify the road-wheel offset against the sensor"),
    LMPC_PARAM(AdaptationParams, steer_offset_max_rad, "rad", 0, 0.2, "bound on the offset"),
    LMPC_PARAM(AdaptationParams, steer_offset_prior_weight, "-", 0, 1e4, "pseudo-samples at 10 m/s saying no offset"),
    LMPC_PARAM(AdaptationParams, steer_offset_max_lat_accel_mps2, "m/s^2", 0, 20, "offset samples below this lateral acceleration"),
    LMPC_PARAM(AdaptationParams, steer_offset_max_steer_rad, "rad", 0, 1, "offset samples below this measured angle"),
    LMPC_PARAM(AdaptationParams, steer_offset_stored, "-", 0, 1, "start from a stored offset"),
    LMPC_PARAM(AdaptationParams, steer_offset_stored_rad, "rad", -0.2, 0.2, "the stored offset"),
    LMPC_PARAM(AdaptationParams, steer_offset_stored_weight, "-", 0, 1e4, "pseudo-samples at 10 m/s behind it"),
    LMPC_PARAM(AdaptationParams, steer_offset_identified_weight, "-", 0, 1e4, "pseudo-samples for Identified"),
    LMPC_PARAM(AdaptationParams, speed_lag, "-", 0, 1, "identify the speed-loop lag"),
    LMPC_PARAM(AdaptationParams, speed_lag_max_s, "s", 0.01, 5, "bound on the speed lag"),
    LMPC_PARAM(AdaptationParams, speed_lag_min_error_mps, "m/s", 0, 2, "smaller speed errors are skipped"),
    LMPC_PARAM(AdaptationParams, speed_lag_prior_weight, "-", 0, 1e4, "pseudo-samples saying no speed lag"),
};

inline constexpr Entry<SupervisorParams> kSupervisorParams[] = {
    LMPC_PARAM(SupervisorParams, mode, "-", 0, 1, "0: the paper's supervisor, 1: the robust one"),
    LMPC_PARAM(SupervisorParams, prediction, "-", 0, 1, "0: RK4 of eq. 3, 1: RK4 of eq. 22"),
    LMPC_PARAM(SupervisorParams, eps_xy_m, "m", 0.01, 20, "eq. 20 region"),
    LMPC_PARAM(SupervisorParams, gamma, "-", 0, 1, "eq. 12 sensitivity"),
    LMPC_PARAM(SupervisorParams, gnss_pos_sigma_m, "m", 1e-4, 5, "GNSS position noise per axis"),
    LMPC_PARAM(SupervisorParams, gnss_heading_sigma_rad, "rad", 1e-5, 0.5, "GNSS heading noise"),
    LMPC_PARAM(SupervisorParams, odo_speed_sigma_mps, "m/s", 1e-4, 2, "wheel-speed noise"),
    LMPC_PARAM(SupervisorParams, odo_yaw_rate_sigma_rps, "rad/s", 1e-5, 0.5, "yaw-rate noise"),
    LMPC_PARAM(SupervisorParams, n_sigma, "-", 1, 20, "gate width in sigmas"),
    LMPC_PARAM(SupervisorParams, heading_rate_allow_rps, "rad/s", 0, 1, "heading-rate allowance with odometry"),
    LMPC_PARAM(SupervisorParams, heading_rate_allow_no_odo_rps, "rad/s", 0, 2, "the same without odometry"),
    LMPC_PARAM(SupervisorParams, speed_err_mps, "m/s", 0, 5, "wheel-speed bias allowance"),
    LMPC_PARAM(SupervisorParams, speed_err_no_odo_mps, "m/s", 0, 10, "commanded against actual speed"),
    LMPC_PARAM(SupervisorParams, speed_err_frac, "-", 0, 0.5, "wheel radius / scale error"),
    LMPC_PARAM(SupervisorParams, yaw_rate_err_rps, "rad/s", 0, 0.5, "gyro bias allowance"),
    LMPC_PARAM(SupervisorParams, yaw_rate_err_no_odo_rps, "rad/s", 0, 1, "commanded yaw-rate allowance"),
    LMPC_PARAM(SupervisorParams, slip_base_rad, "rad", 0, 0.2, "rear slip allowance at zero lateral acceleration"),
    LMPC_PARAM(SupervisorParams, odo_sample_age_s, "s", 0, 1, "odometry sample age allowance"),
    LMPC_PARAM(SupervisorParams, slip_per_lat_accel_rad_per_mps2, "rad/(m/s^2)", 0, 0.1, "rear slip per lateral acceleration"),
    LMPC_PARAM(SupervisorParams, slip_model, "-", 0, 1, "predict with the slip model"),
    LMPC_PARAM(SupervisorParams, slip_yaw_accel_gain_s, "s", 0, 0.2, "slip per yaw acceleration (default)"),
    LMPC_PARAM(SupervisorParams, slip_lat_gain_max_rad_per_mps2, "rad/(m/s^2)", 0, 0.2, "bound on k_lat"),
    LMPC_PARAM(SupervisorParams, slip_yaw_accel_gain_max_s, "s", 0, 0.5, "bound on k_yaw_accel"),
    LMPC_PARAM(SupervisorParams, slip_gain_sigma_rad_per_mps2, "rad/(m/s^2)", 1e-6, 0.1, "prior spread of k_lat"),
    LMPC_PARAM(SupervisorParams, slip_yaw_accel_sigma_s, "s", 1e-6, 0.5, "prior spread of k_yaw_accel"),
    LMPC_PARAM(SupervisorParams, slip_adapt_time_s, "s", 0.1, 600, "slip RLS forgetting time"),
    LMPC_PARAM(SupervisorParams, slip_min_chord_m, "m", 0, 10, "shorter chords are not used"),
    LMPC_PARAM(SupervisorParams, slip_max_rad, "rad", 0, 1, "bound on the modelled slip"),
    LMPC_PARAM(SupervisorParams, slip_adapt_max_cusum_ratio, "-", 0, 1, "slip learned only below this CUSUM ratio"),
    LMPC_PARAM(SupervisorParams, slip_err_per_lat_accel_rad_per_mps2, "rad/(m/s^2)", 0, 0.1, "slip-model residual allowance"),
    LMPC_PARAM(SupervisorParams, slip_err_per_yaw_accel_s, "s", 0, 0.1, "residual per yaw acceleration"),
    LMPC_PARAM(SupervisorParams, slip_linear_lat_accel_mps2, "m/s^2", 0, 20, "linear tire range"),
    LMPC_PARAM(SupervisorParams, slip_sat_per_lat_accel_rad_per_mps2, "rad/(m/s^2)", 0, 0.2, "saturation allowance beyond it"),
    LMPC_PARAM(SupervisorParams, speed_scale_adapt_time_s, "s", 1, 3600, "wheel-speed scale RLS time"),
    LMPC_PARAM(SupervisorParams, speed_scale_max, "-", 0, 0.5, "bound on the identified scale error"),
    LMPC_PARAM(SupervisorParams, cusum_identified_sigmas, "-", 0, 10, "slack widening per identified sigma"),
    LMPC_PARAM(SupervisorParams, cusum_slack_mps, "m/s", 0, 5, "lateral CUSUM slack"),
    LMPC_PARAM(SupervisorParams, cusum_along_slack_mps, "m/s", 0, 5, "along-track CUSUM slack"),
    LMPC_PARAM(SupervisorParams, cusum_threshold_m, "m", 0.01, 20, "position CUSUM threshold"),
    LMPC_PARAM(SupervisorParams, cusum_yaw_slack_rps, "rad/s", 0, 0.5, "heading CUSUM slack"),
    LMPC_PARAM(SupervisorParams, cusum_yaw_threshold_rad, "rad", 0.001, 1, "heading CUSUM threshold"),
    LMPC_PARAM(SupervisorParams, variance_window_s, "s", 0.1, 60, "innovation variance window"),
    LMPC_PARAM(SupervisorParams, variance_ratio_threshold, "-", 1, 100, "variance alarm ratio"),
    LMPC_PARAM(SupervisorParams, rollback_quiet_cusum_ratio, "-", 0, 1, "anchor kept below this CUSUM ratio"),
    LMPC_PARAM(SupervisorParams, rollback_max_age_s, "s", 0, 60, "oldest anchor rolled back to"),
    LMPC_PARAM(SupervisorParams, reacquire_count, "-", 1, 100, "consistent fixes ending dead reckoning"),
    LMPC_PARAM(SupervisorParams, restart_carry_max_bound_m, "m", 0, 100, "largest pose bound a restart carries"),
    LMPC_PARAM(SupervisorParams, dr_budget_time_s, "s", 0.1, 60, "dead-reckoning time budget"),
    LMPC_PARAM(SupervisorParams, dr_budget_distance_m, "m", 0.1, 1000, "dead-reckoning distance budget"),
    LMPC_PARAM(SupervisorParams, heading_budget_time_s, "s", 0.1, 600, "predicted-heading time budget"),
    LMPC_PARAM(SupervisorParams, lever_arm_heading_tol_rad, "rad", 0, 1, "fix moved along the predicted heading beyond this"),
};

}  // namespace lmpc::params
