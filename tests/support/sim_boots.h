// Priors for simulated boots (model/lab/sim_boots.h makes the boots).
#pragma once
#include "model/base/rng.h"
#include "model/bias_prior.h"
#include "model/gyro_sim.h"
#include "model/lab/sim_boots.h"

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

}  // namespace gyrod::test
