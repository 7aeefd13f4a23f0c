// The key lists of the sections that config/sim.yaml shares between the offline lane-change
// experiment (sim_config.cpp) and the daemon (daemon_config.cpp), so that both loaders accept
// the same file and still reject unknown keys. Private to src/runtime.
#pragma once

#include <initializer_list>

namespace adpilot::runtime::config_keys {

inline constexpr std::initializer_list<const char*> kSections = {
    "devices",   "pwm",       "vehicle", "lane",    "control", "exploration", "schedule", "safety",
    "estimator", "telemetry", "runtime", "storage", "sim",     "depth",       "platoon"};

inline constexpr std::initializer_list<const char*> kPlatoon = {
    "enabled",          "leader_id",         "standstill_m",   "headway_s",
    "gain_per_s",       "max_speed_mps",     "max_accel_mps2", "max_decel_mps2",
    "max_steering_rad", "leader_max_age_us", "min_distance_m"};

inline constexpr std::initializer_list<const char*> kVehicle = {"mass_kg",
                                                                "yaw_inertia_kgm2",
                                                                "cornering_front_n_per_rad",
                                                                "cornering_rear_n_per_rad",
                                                                "cg_to_front_m",
                                                                "cg_to_rear_m",
                                                                "speed_mps",
                                                                "length_m"};

inline constexpr std::initializer_list<const char*> kLane = {
    "width_m",        "length_m",   "count",     "lane0_centre_y_m",
    "road_start_x_m", "start_lane", "convention"};

inline constexpr std::initializer_list<const char*> kControl = {"sample_time_s",
                                                                "k0",
                                                                "q_diag",
                                                                "r_diag",
                                                                "learning_samples",
                                                                "learn_from",
                                                                "window_timeout_s",
                                                                "identify",
                                                                "servo_time_constant_s",
                                                                "trial",
                                                                "epsilon",
                                                                "max_iterations",
                                                                "rank_tolerance",
                                                                "speed_bin_edges_mps",
                                                                "fallback_to_nearest_learned",
                                                                "learn",
                                                                "cruise_speed_mps",
                                                                "follow_speed_mps",
                                                                "max_steering_rad",
                                                                "feedback",
                                                                "output_feedback"};

inline constexpr std::initializer_list<const char*> kExploration = {
    "amplitude_rad", "omega_min_rad_s", "omega_max_rad_s", "count", "seed"};

// discretisation, test_steps, measurement_noise_std and seed are the offline experiment's;
// discretisation and seed are also the daemon simulator's plant form and noise seed.
inline constexpr std::initializer_list<const char*> kSim = {"discretisation",
                                                            "test_steps",
                                                            "measurement_noise_std",
                                                            "seed",
                                                            "physics_step_s",
                                                            "speed_time_constant_s",
                                                            "initial_x1_m",
                                                            "initial_heading_rad",
                                                            "position_rate_hz",
                                                            "imu_rate_hz",
                                                            "position_noise_m",
                                                            "gyro_noise_radps",
                                                            "position_latency_s",
                                                            "realistic",
                                                            "servo_time_constant_s",
                                                            "tyre_model",
                                                            "tyre_friction_mu",
                                                            "gyro_bias_radps",
                                                            "gyro_bias_walk_radps_per_sqrt_s",
                                                            "position_noise_correlation_s",
                                                            "position_dropout_probability",
                                                            "position_dropout_burst_s",
                                                            "lateral_gust_n",
                                                            "lateral_gust_time_constant_s",
                                                            "floor_roughness_radps",
                                                            "learning_state",
                                                            "neighbour_rate_hz",
                                                            "depth_rate_hz",
                                                            "depth_max_range_m",
                                                            "scenario",
                                                            "duration_s"};

// A scenario's `sim:` block: the sensor noise levels and the effects (sim_effects.hpp).
inline constexpr std::initializer_list<const char*> kScenarioSim = {
    "position_noise_m",
    "gyro_noise_radps",
    "position_latency_s",
    "realistic",
    "servo_time_constant_s",
    "tyre_model",
    "tyre_friction_mu",
    "gyro_bias_radps",
    "gyro_bias_walk_radps_per_sqrt_s",
    "position_noise_correlation_s",
    "position_dropout_probability",
    "position_dropout_burst_s",
    "lateral_gust_n",
    "lateral_gust_time_constant_s",
    "floor_roughness_radps"};

}  // namespace adpilot::runtime::config_keys
