// Simulated boots of one device for the sim tier: the label is the true bias.
#pragma once
#include <vector>

#include "model/base/rng.h"
#include "model/bias_prior.h"
#include "model/gyro_sim.h"
#include "model/lab/evaluation.h"

namespace gyrod::test {

// A prior for this boot centred on its true turn-on bias with sigma_rad_s on
// every axis, its error drawn from a stream of its own (seed, boot), apart from
// the boot's; no prior when sigma_rad_s is not positive.
inline BiasPrior prior_about_truth(const GyroSimulator& sim, double sigma_rad_s, uint64_t seed) {
    BiasPrior prior;
    if (!(sigma_rad_s > 0)) return prior;
    Rng rng(mix_seed(seed, uint64_t(sim.config().boot)));
    prior.valid = true;
    prior.sigma_rad_s = Vec3::Constant(sigma_rad_s);
    for (int a = 0; a < 3; ++a) prior.bias_rad_s[a] = sim.turn_on_bias()[a] + rng.normal(0, sigma_rad_s);
    return prior;
}

inline std::vector<EvalRecording> sim_boots(SimConfig c, int n, double seconds) {
    std::vector<EvalRecording> out;
    for (int b = 0; b < n; ++b) {
        c.boot = uint32_t(b);
        GyroSimulator sim(c);
        EvalRecording r;
        r.rate_hz = c.rate_hz;
        r.gyro_rad_s.resize(size_t(seconds * c.rate_hz));
        ImuSample s;
        SimTruth t;
        for (auto& g : r.gyro_rad_s) {
            sim.next(s, t);
            g = s.gyro_rad_s;
        }
        r.label_rad_s = t.bias_rad_s;
        out.push_back(std::move(r));
    }
    return out;
}

}  // namespace gyrod::test
