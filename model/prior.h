// The prior for this boot, from earlier boots of the same device.
#pragma once
#include <algorithm>
#include <vector>

#include "model/calibrator.h"

namespace gyrod {

struct BootRecord {
    Vec3 bias_rad_s = Vec3::Zero();
    Vec3 sigma_rad_s = Vec3::Zero();
    double temp_c = 0;
    bool has_temp = false;
    double unix_s = 0;     // wall time the estimate was made (s)
    double still_s = 0;    // still time behind it (s)
};

struct PriorOptions {
    double default_repeatability_rad_s = 5e-3;  // turn-on spread before history can tell (rad/s)
    int min_boots_for_spread = 3;               // boots needed to estimate the spread (-)
};

// One scalar Kalman update with innovation gating: when the measurement z
// (variance R) disagrees with the state x (variance P) by more than gate_sigma
// standard deviations, P is first inflated to what the innovation implies, so
// a wrong or overconfident prior cannot drag the estimate.
inline void fuse_gated(double& x, double& P, double z, double R, double gate_sigma = 3.0) {
    const double innov = z - x;
    if (innov * innov > gate_sigma * gate_sigma * (P + R)) P = std::max(P, innov * innov - R);
    const double K = P / (P + R);
    x += K * innov;
    P *= (1.0 - K);
}

// Median of the boot biases, with sigma from the boot-to-boot spread (MAD)
// combined with the estimate's own sigma. Few boots: the default repeatability.
BiasPrior prior_from_history(const std::vector<BootRecord>& history, const PriorOptions& options);

}  // namespace gyrod
