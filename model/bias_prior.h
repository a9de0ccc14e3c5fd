// What the model knows of a device before this boot's data, and the one
// update that fuses a measurement into it: the bottom of the model, below
// both the calibrator and the prior built from a device's history.
#pragma once
#include <algorithm>
#include <array>
#include <vector>

#include "model/allan_meter.h"
#include "model/types.h"

namespace gyrod {

// The most bins of a settling profile (BiasEstimate::settling).
inline constexpr int kMaxSettlingBins = 16;

// One boot's early still data as they stood from its settled mean, binned by
// time since power-up: what the device's settling looked like, whatever its
// shape. Bin k covers [k, k + 1) * bin_s after the first sample.
struct SettlingProfile {
    double bin_s = 0;                                    // bin width (s); 0: not measured
    int bins = 0;                                        // bins used, up to kMaxSettlingBins
    std::array<Vec3, kMaxSettlingBins> offset_rad_s{};   // bin mean minus the settled mean (rad/s)
    std::array<double, kMaxSettlingBins> var_rad2_s2{};  // that difference's noise variance; 0: no data in the bin
    bool measured() const { return bin_s > 0 && bins > 0; }
};

// What the model knows before this boot's data (from the state store).
struct BiasPrior {
    bool valid = false;
    Vec3 bias_rad_s = Vec3::Zero();   // at temp_ref_c when has_temp_model
    Vec3 sigma_rad_s = Vec3::Zero();  // 68.27 % half-width of what the prior says of this boot's bias
    // A prior learned from a few boots is a mixture of normals over the spread
    // those boots leave possible, with tails a normal of sigma_rad_s lacks:
    // as two normals, the core the filter starts from and a wider tail, of
    // probability tail_probability (0: the prior is the one normal).
    Vec3 core_sigma_rad_s = Vec3::Zero();
    Vec3 tail_sigma_rad_s = Vec3::Zero();
    Vec3 tail_probability = Vec3::Zero();
    bool has_temp_model = false;
    Vec3 temp_slope_rad_s_per_c = Vec3::Zero();  // d bias / d temperature (rad/s/degC)
    Vec3 temp_slope_sigma = Vec3::Zero();        // its 1-sigma (rad/s/degC)
    double temp_ref_c = 0;                       // temperature of bias_rad_s (degC)
    // The power-on transient as this device's earlier boots measured it, each
    // by its own data alone: the amplitude and that measure's variance, per
    // axis. The calibrator weighs them against the amplitude it assumes for
    // any device, each by how much it told.
    struct TransientMeasure {
        Vec3 amplitude_rad_s = Vec3::Zero();
        Vec3 var_rad2_s2 = Vec3::Zero();
    };
    std::vector<TransientMeasure> transients;
    // Per earlier boot that measured it, the log Bayes factor for an offset
    // in its early still data (-): the calibrator learns from them how often
    // this device's early data carry more than the transient modelled.
    std::vector<double> early_offset_log_bfs;
    // Per earlier boot that measured it, its settling profile: the
    // calibrator learns from them the shape this device's settling takes.
    std::vector<SettlingProfile> settling_profiles;
    // The Allan sums of the device's still data on earlier boots, from which
    // its bias instability is learned.
    AllanSums allan;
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

}  // namespace gyrod
