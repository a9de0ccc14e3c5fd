// Overlapping Allan deviation of a rate record, and a fit of the IEEE-952 terms.
#pragma once
#include <vector>

#include "model/types.h"

namespace gyrod {

struct AllanPoint {
    double tau_s = 0;                 // cluster time (s)
    Vec3 adev_rad_s;                  // Allan deviation per axis (rad/s)
    double clusters = 0;              // number of overlapping terms averaged
    double independent_clusters = 0;  // record length / cluster size, for the estimate's uncertainty
};

// rates: one row per sample (rad/s); rate_hz: sample rate. points_per_decade
// log-spaced cluster sizes from one sample up to a tenth of the record.
std::vector<AllanPoint> allan_deviation(const std::vector<Vec3>& rates, double rate_hz, int points_per_decade = 10);

struct NoiseFit {
    Vec3 quantization_rad = Vec3::Zero();        // Q (rad)
    Vec3 arw_rad_s_sqrt_hz = Vec3::Zero();       // N (rad/s/sqrt(Hz))
    Vec3 bias_instability_rad_s = Vec3::Zero();  // B (rad/s), flicker floor / 0.664
    Vec3 rrw_rad_s_sqrt_s = Vec3::Zero();        // K (rad/s/sqrt(s))
};

// Weighted least squares of sigma^2(tau) = 3Q^2/tau^2 + N^2/tau + (0.664B)^2 + K^2 tau/3,
// relative errors, terms that come out negative dropped and refitted.
NoiseFit fit_noise_terms(const std::vector<AllanPoint>& adev);

}  // namespace gyrod
