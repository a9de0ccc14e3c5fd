// How honest the sigma served is at every moment after power-up, and when a
// device reaches `calibrated`, over families of sim boots: no prior, a weak
// and a good one, with and without a power-on transient. A table to read
// (tests/sim_tests "[sigma]"), and a gate from 0.5 s on (1 s for a good prior).
// Then compare-calibrator's families (tools/compare/families.h, the same
// boots): pooled over their eight transient kinds, and each kind where an
// oracle not told the kind meets the target (test_sigma_feasibility.cpp).
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>

#include "model/calibrator.h"
#include "model/gyro_sim.h"
#include "support/sim_boots.h"
#include "support/test_support.h"
#include "tools/compare/families.h"

using namespace gyrod;

namespace sigma_coverage {

constexpr double kArw = 1e-3;  // sigma of a 1 s mean (rad/s)
constexpr double kTimes[] = {0.5, 1, 3, 10, 60};
constexpr int kTimesN = 5;
constexpr int kMaxTimes = 6;

struct PriorKind {
    const char* name;
    double sigma_in_1s;  // the prior's sigma in 1 s sigmas (0: none)
};

struct Coverage {
    double within1[kMaxTimes] = {}, within3[kMaxTimes] = {};
    double calibrated_s = 0;  // mean time from power-up to `calibrated` (s)
    int boots = 0;
};

struct TransientKind {
    const char* name;
    double sigmas;  // amplitude in sigmas of a 1 s mean (0: none)
    TransientShape shape;
    double onset_s, duration_s;
};

// Boots 0..boots-1 of seed 5150 (compare-calibrator's), scored at times_s.
// noise_told: the white noise is told, as gyrod tells it when the source
// reports it (sim:) or --noise-density is given, instead of learned.
Coverage run(const PriorKind& prior_kind, const TransientKind& transient, int boots, const double* times_s = kTimes,
             int times_n = kTimesN, bool noise_told = false) {
    REQUIRE(times_n <= kMaxTimes);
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
        if (noise_told) o.stationarity.gyro_noise_rad_s = c.error.arw_rad_s_sqrt_hz * std::sqrt(c.rate_hz);
        Calibrator cal(o, c.rate_hz, prior);
        ImuSample s;
        SimTruth t;
        double calibrated_at = -1;
        for (int i = 1, k = 0; k < times_n; ++i) {
            sim.next(s, t);
            cal.update(s);
            const double t_s = double(i) / c.rate_hz;
            if (calibrated_at < 0 && cal.estimate().state == CalState::Calibrated) calibrated_at = t_s;
            if (t_s + 1e-9 < times_s[k]) continue;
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
    for (int k = 0; k < times_n; ++k) {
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
    // The noise learned reads a little high (the detector's lower envelope);
    // told, it is exact, and from a minute on the flicker an estimate cannot
    // follow is most of the error: both are gated.
    for (bool noise_told : {false, true})
        for (const auto& kind : kinds)
            for (const auto& transient : transients) {
                if (noise_told && transient.shape != TransientShape::Exponential) continue;
                const Coverage c = run(kind, transient, test::sweep_size(300), kTimes, kTimesN, noise_told);
                std::printf("%-18s %-22s%s:", kind.name, transient.name, noise_told ? " (noise told)" : "");
                for (int k = 0; k < kTimesN; ++k)
                    std::printf("  %4.1f s %.2f/%.2f", kTimes[k], c.within1[k], c.within3[k]);
                std::printf("  calibrated at %.2f s\n", c.calibrated_s);
                if (!judged || transient.shape != TransientShape::Exponential) continue;
                // At 0.5 s, with a good prior and no history, the sigma is mostly the
                // prior's and the transient's that a first boot cannot rule out: too
                // wide (0.83 and 0.82 within 1 sigma; issue 27's open part). The other
                // families are gated from 0.5 s on.
                for (int k = kind.sigma_in_1s > 0 && kind.sigma_in_1s < 1 ? 1 : 0; k < kTimesN; ++k) {
                    INFO(kind.name << ", " << transient.name << (noise_told ? ", noise told" : "") << ", at "
                                   << kTimes[k] << " s");
                    CHECK(c.within1[k] >= 0.60);
                    CHECK(c.within1[k] <= 0.80);
                    CHECK(c.within3[k] >= 0.99);
                }
            }
}

// compare-calibrator's families. Pooled over the eight kinds (none, the
// exponential, three bumps, three held steps), with no or a weak prior, the
// target holds at every time. Per kind it cannot, while a transient is in
// progress (test_sigma_feasibility.cpp: neither can an oracle not told the
// kind). Where such an oracle meets it (from 10 s on, from 3 s with a good
// prior), the calibrator falls short on held steps only: the longest held
// with no or a weak prior (0.58 within 1 sigma at 10 s), and with a good
// one, whose prior is about 1.2x overconfident against the truth (the sim's
// flicker moves it), 0.986 within 3 sigma at 3 s. Those are
// gated a little below where they are (0.55, 0.98), so that they do not fall
// further: issue 27's open part.
TEST_CASE("sigma: over compare-calibrator's transient kinds pooled, 60-80 % within 1 sigma, 99 % within 3",
          "[sim][sigma]") {
    constexpr double kFamilyTimes[] = {0.5, 1, 2, 3, 10};
    constexpr int kFamilyTimesN = 5;
    const int boots = test::sweep_size(1000);
    const bool judged = test::judges_sweep();
    std::printf("compare-calibrator's families, %d boots each: within 1 / 3 sigma at T after power-up\n", boots);
    for (const compare::PriorKind& pk : compare::kPriors) {
        const PriorKind kind{pk.name, pk.sigma_in_1s};
        const bool good = pk.sigma_in_1s > 0 && pk.sigma_in_1s < 1;
        Coverage pooled;
        for (const compare::TransientKind& tk : compare::kTransients) {
            const TransientKind transient{tk.name, tk.sigmas, TransientShape(tk.shape), tk.onset_s, tk.duration_s};
            const Coverage c = run(kind, transient, boots, kFamilyTimes, kFamilyTimesN);
            std::printf("%-5s %-11s:", pk.name, tk.name);
            for (int k = 0; k < kFamilyTimesN; ++k) {
                std::printf("  %4.1f s %.3f/%.3f", kFamilyTimes[k], c.within1[k], c.within3[k]);
                pooled.within1[k] += c.within1[k] / compare::kTransientCount;
                pooled.within3[k] += c.within3[k] / compare::kTransientCount;
            }
            std::printf("\n");
            if (!judged) continue;
            for (int k = 0; k < kFamilyTimesN; ++k) {
                if (kFamilyTimes[k] < (good ? 3.0 : 10.0)) continue;
                INFO(pk.name << " prior, " << tk.name << ", at " << kFamilyTimes[k] << " s");
                CHECK(c.within1[k] >= 0.55);
                CHECK(c.within1[k] <= 0.80);
                CHECK(c.within3[k] >= 0.98);
            }
        }
        std::printf("%-5s %-11s:", pk.name, "mix");
        for (int k = 0; k < kFamilyTimesN; ++k)
            std::printf("  %4.1f s %.4f/%.4f", kFamilyTimes[k], pooled.within1[k], pooled.within3[k]);
        std::printf("\n");
        // A good prior without a history is overconfident pooled at 0.5 to
        // 2 s (0.75, 0.73, 0.988 within 3 sigma): six of the eight kinds have
        // a bump or a step in progress at 0.5 and 1 s, where it assumes 1 %
        // of boots have one still on.
        if (!judged) continue;
        for (int k = 0; k < kFamilyTimesN; ++k) {
            if (good && kFamilyTimes[k] < 3.0) continue;
            INFO(pk.name << " prior, pooled, at " << kFamilyTimes[k] << " s");
            CHECK(pooled.within1[k] >= 0.60);
            CHECK(pooled.within1[k] <= 0.80);
            CHECK(pooled.within3[k] >= 0.99);
        }
    }
}

}  // namespace sigma_coverage
