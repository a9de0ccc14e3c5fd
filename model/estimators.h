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

// A mixture of n normals (weights w, means m, variances v) is served as one
// normal about center. Its moments' variance alone leaves more than 1 %
// beyond 2.58 of its sigmas when a small, far component holds some of it:
// this is the sigma that puts 1 % of the mixture beyond 2.58 sigmas, as a
// normal's 99 % interval would, or 0 where the moments' sigma does.
double mixture_sigma_99(const double* w, const double* m, const double* v, int n, double center, double moments_var);

}  // namespace gyrod
