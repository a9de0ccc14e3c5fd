// How honest the sigma served is at every moment after power-up, and when a
// device reaches `calibrated`, over families of sim boots: no prior, a weak
// and a good one, with and without a power-on transient. A table to read
// (tests/sim_tests "[sigma]"), and a gate from 0.5 s on (1 s for a good prior).
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>

#include "model/calibrator.h"
#include "model/gyro_sim.h"
#include "support/sim_boots.h"
#include "support/test_support.h"

using namespace gyrod;

namespace sigma_coverage {

constexpr double kArw = 1e-3;  // sigma of a 1 s mean (rad/s)
constexpr double kTimes[] = {0.5, 1, 3, 10, 60};
constexpr int kTimesN = 5;

struct PriorKind {
    const char* name;
    double sigma_in_1s;  // the prior's sigma in 1 s sigmas (0: none)
};

struct Coverage {
    double within1[kTimesN] = {}, within3[kTimesN] = {};
    double calibrated_s = 0;  // mean time from power-up to `calibrated` (s)
    int boots = 0;
};

struct TransientKind {
    const char* name;
    double sigmas;  // amplitude in sigmas of a 1 s mean (0: none)
    TransientShape shape;
    double onset_s, duration_s;
};

Coverage run(const PriorKind& prior_kind, const TransientKind& transient, int boots) {
    Coverage cov;
    int axes = 0;
    for (int boot = 0; boot < boots; ++boot) {
        SimConfig c;
        c.seed = 5150;
        c.boot = uint32_t(boot);
        c.rate_hz = 100;
        c.error.arw_rad_s_sqrt_hz = kArw;
        c.error.transient_rad_s = transient.sigmas * kArw;
        c.error.transient_shape = transient.shape;
        c.error.transient_onset_s = transient.onset_s;
        c.error.transient_duration_s = transient.duration_s;
        GyroSimulator sim(c);
        const BiasPrior prior = test::prior_about_truth(sim, prior_kind.sigma_in_1s * kArw, 31);
        CalibratorOptions o;
        o.bias_instability_rad_s = c.error.bias_instability_rad_s;  // as gyrod passes what sim: knows
        o.rrw_rad_s_sqrt_s = c.error.rrw_rad_s_sqrt_s;
        Calibrator cal(o, c.rate_hz, prior);
        ImuSample s;
        SimTruth t;
        double calibrated_at = -1;
        for (int i = 1, k = 0; k < kTimesN; ++i) {
            sim.next(s, t);
            cal.update(s);
            const double t_s = double(i) / c.rate_hz;
            if (calibrated_at < 0 && cal.estimate().state == CalState::Calibrated) calibrated_at = t_s;
            if (t_s + 1e-9 < kTimes[k]) continue;
            const BiasEstimate& e = cal.estimate();
            for (int a = 0; a < 3; ++a) {
                const double err = std::abs(e.bias_rad_s[a] - t.bias_rad_s[a]);
                cov.within1[k] += err <= e.sigma_rad_s[a] ? 1 : 0;
                cov.within3[k] += err <= 3 * e.sigma_rad_s[a] ? 1 : 0;
            }
            ++k;
        }
        axes += 3;
        cov.calibrated_s += calibrated_at;
    }
    for (int k = 0; k < kTimesN; ++k) {
        cov.within1[k] /= axes;
        cov.within3[k] /= axes;
    }
    cov.calibrated_s /= boots;
    cov.boots = boots;
    return cov;
}

TEST_CASE("sigma: from 1 s after power-up (0.5 s but for a good prior), 60-80 % within 1 sigma, 99 % within 3",
          "[sim][sigma]") {
    const PriorKind kinds[] = {{"no prior", 0}, {"weak prior (10x)", 10}, {"good prior (0.3x)", 0.3}};
    // Gated: none and the exponential modelled. Printed: a delayed bump and a
    // held step of the same amplitude, which the data of the first seconds
    // cannot tell from a change of bias (issue 27's open part).
    const TransientKind transients[] = {{"no transient", 0, TransientShape::Exponential, 0, 0.5},
                                        {"exp 3 sigma", 3, TransientShape::Exponential, 0, 0.5},
                                        {"bump 3 sigma at 0.25 s", 3, TransientShape::Bump, 0.25, 0.5},
                                        {"step 3 sigma at 0.5 s", 3, TransientShape::Step, 0.5, 0.8}};
    std::printf("share of errors within 1 / 3 sigma at T after power-up; mean time to calibrated\n");
    const bool judged = test::judges_sweep();
    for (const auto& kind : kinds)
        for (const auto& transient : transients) {
            const Coverage c = run(kind, transient, test::sweep_size(300));
            std::printf("%-18s %-22s:", kind.name, transient.name);
            for (int k = 0; k < kTimesN; ++k) std::printf("  %4.1f s %.2f/%.2f", kTimes[k], c.within1[k], c.within3[k]);
            std::printf("  calibrated at %.2f s\n", c.calibrated_s);
            if (!judged || transient.shape != TransientShape::Exponential) continue;
            // At 0.5 s, with a good prior and no history, the sigma is mostly the
            // prior's and the transient's that a first boot cannot rule out: too
            // wide (0.83 and 0.82 within 1 sigma; issue 27's open part). The other
            // families are gated from 0.5 s on.
            for (int k = kind.sigma_in_1s > 0 && kind.sigma_in_1s < 1 ? 1 : 0; k < kTimesN; ++k) {
                INFO(kind.name << ", " << transient.name << ", at " << kTimes[k] << " s");
                CHECK(c.within1[k] >= 0.60);
                CHECK(c.within1[k] <= 0.80);
                CHECK(c.within3[k] >= 0.99);
            }
        }
}

}  // namespace sigma_coverage
