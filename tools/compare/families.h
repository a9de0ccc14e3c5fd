// The sim families compare-calibrator scores, and the stream between its two
// mains: one writes boots of the current simulator, the other runs the
// Calibrator of whichever commit it is built against. Only API that every
// commit since the transient model has is used here (Calibrator, its
// options' B and K, BiasPrior, ImuSample).
#pragma once
#include <cstdint>

namespace compare {

constexpr double kArw = 1e-3;  // sigma of a 1 s mean (rad/s)
constexpr double kRateHz = 100;

struct PriorKind {
    const char* name;
    double sigma_in_1s;  // the prior's sigma in 1 s sigmas (0: none)
};
inline constexpr PriorKind kPriors[] = {{"none", 0}, {"weak", 10}, {"good", 0.3}};

struct TransientKind {
    const char* name;
    double sigmas;  // amplitude in 1 s sigmas (0: none)
    int shape;      // TransientShape: 0 exponential, 1 bump, 2 step
    double onset_s, duration_s;
};
inline constexpr TransientKind kTransients[] = {{"none", 0, 0, 0, 0.5},          {"exp", 3, 0, 0, 0.5},
                                                {"bump0/.2", 3, 1, 0, 0.2},      {"bump.25/.5", 3, 1, 0.25, 0.5},
                                                {"bump.5/.8", 3, 1, 0.5, 0.8},   {"step0/.2", 3, 2, 0, 0.2},
                                                {"step.25/.5", 3, 2, 0.25, 0.5}, {"step.5/.8", 3, 2, 0.5, 0.8}};
constexpr int kTransientCount = int(sizeof kTransients / sizeof kTransients[0]);

// A family: every prior with every transient.
constexpr int kFamilyCount = int(sizeof kPriors / sizeof kPriors[0]) * kTransientCount;
inline const PriorKind& prior_of(int family) { return kPriors[family / kTransientCount]; }
inline const TransientKind& transient_of(int family) { return kTransients[family % kTransientCount]; }

struct BootHeader {
    int32_t family, samples;
    int32_t prior_valid;
    double prior_bias_rad_s[3], prior_sigma_rad_s[3];
    double bias_instability_rad_s, rrw_rad_s_sqrt_s;
};

struct SampleRecord {
    int64_t t_ns, accel_t_ns;
    double gyro_rad_s[3], accel_m_s2[3], true_bias_rad_s[3], temp_c;
    int32_t has_accel, has_temp;
};

}  // namespace compare
