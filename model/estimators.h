// Classical bias estimators over a still window, each returning bias and
// sigma per axis. Scratch buffers are the caller's, so nothing allocates
// once they are sized.
#pragma once
#include <span>
#include <vector>

#include "model/types.h"

namespace gyrod {

struct WindowEstimate {
    Vec3 bias_rad_s = Vec3::Zero();
    Vec3 sigma_rad_s = Vec3::Zero();
};

// The baseline: the window mean; sigma = s / sqrt(n) with s the sample std
// (or noise_sigma_rad_s per sample when given, > 0).
WindowEstimate estimate_mean(std::span<const Vec3> window, double noise_sigma_rad_s = 0);

// Per-axis median; sigma = 1.2533 * s_robust / sqrt(n) (its efficiency on Gaussian noise).
WindowEstimate estimate_median(std::span<const Vec3> window, std::vector<double>& scratch);

// Huber M-estimator (k = 1.345 robust standard deviations, 95 % efficient on
// Gaussian noise) by iteratively reweighted least squares from the median, with
// the scale from the MAD. Down-weights taps and bumps without discarding the window.
WindowEstimate estimate_huber(std::span<const Vec3> window, std::vector<double>& scratch, double k = 1.345);

}  // namespace gyrod
