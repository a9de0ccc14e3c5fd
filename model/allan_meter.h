// The device's bias instability B, learned from its own still data: the
// overlapping Allan variance of 1 s cluster means within still stretches, at
// tau = 1, 2, 4 ... 64 s, summed over every still stretch of every boot (the
// sums travel in the state file), and a fit of white noise, flicker and rate
// random walk to them (the lab's fit_noise_terms does the same for whole
// recordings, with the quantization term, above the model). Fixed memory,
// no allocation per sample; the work per sample is one add, per second a
// few hundred.
#pragma once
#include <array>
#include <vector>

#include "model/types.h"

namespace gyrod {

constexpr int kAllanLevels = 7;  // tau = 2^j s, j < kAllanLevels

// Sums of the Allan terms per level (mean over axes of half the squared
// difference of adjacent cluster means), the same per axis, and how many
// terms. The pooled sums pin B; the per-axis ones a K that one axis alone
// may have (one axis of the real x_stat_6 walks ten times the others).
struct AllanSums {
    std::array<double, kAllanLevels> sum_rad2_s2{}, terms{};
    std::array<Vec3, kAllanLevels> axis_sum_rad2_s2 = zero_levels();  // Eigen's {} leaves them unset
    bool empty() const;
    // Finite, non-negative and consistent (what a state file may hold).
    bool plausible() const;
    // Sums from before the per-axis ones were kept: each axis as the mean.
    void axes_from_pooled();
    static std::array<Vec3, kAllanLevels> zero_levels() {
        std::array<Vec3, kAllanLevels> levels;
        for (Vec3& v : levels) v.setZero();
        return levels;
    }
};

struct AllanFit {
    bool valid = false;                 // enough still data for B to mean something
    double bias_instability_rad_s = 0;  // B (rad/s)
    double relative_error = 0;          // 1-sigma of (0.664 B)^2, relative (-)
    // The rate random walk K, when the fit holds one (0 when it drops it).
    double rrw_rad_s_sqrt_s = 0;    // K (rad/s/sqrt(s))
    double rrw_relative_error = 0;  // 1-sigma of K^2, relative (-)
    // A K, its square known to within this share.
    bool rrw_known(double max_relative_error) const {
        return rrw_rad_s_sqrt_s > 0 && rrw_relative_error <= max_relative_error;
    }
    // Per axis, the fit's K^2 term with K kept whatever its sign, and its
    // 1-sigma ((rad/s)^2/s); 0 and 0 where an axis has too few levels.
    Vec3 axis_rrw2_rad2_s3 = Vec3::Zero(), axis_rrw2_sigma_rad2_s3 = Vec3::Zero();
};

class StillAllanMeter {
public:
    // history: the sums of earlier boots (from the state file); they count as
    // at most max_terms_per_level each, so a device's old data fade.
    StillAllanMeter(double rate_hz, const AllanSums& history = {}, double max_terms_per_level = 3600);
    // One sample and whether the detector calls it still; a moving sample
    // ends the stretch. True when a cluster ended (the sums moved).
    bool add(const Vec3& gyro_rad_s, bool still);
    const AllanSums& sums() const { return sums_; }
    // The fit of white noise, flicker and rate random walk to the sums. B is
    // valid once its (0.664 B)^2 is known to within max_relative_error; how
    // well K is known is AllanFit::rrw_known's to judge.
    AllanFit fit(double max_relative_error = 0.5) const;

private:
    void end_cluster();
    int per_cluster_;
    double max_terms_;
    Vec3 cluster_sum_ = Vec3::Zero();
    int cluster_n_ = 0;
    std::vector<Vec3> means_;  // the current stretch's last 2 * 2^(levels-1) cluster means (ring)
    size_t head_ = 0, stretch_ = 0;
    AllanSums sums_;
};

}  // namespace gyrod
