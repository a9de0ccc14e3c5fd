// Reads write_boots' stream, runs the Calibrator this is built against, and
// prints per family and time after power-up: the share of errors within 1
// and 3 sigma, the RMS error over the better of the prior alone and the plain
// mean since power-up, and the mean time to `calibrated`. Issue 27 sets the
// sigma targets at 0.5, 1, 3, 10 and 60 s and the RMS one at 0.5 to 3 s:
// only those are marked. A share that misses its target by less than two
// standard errors of its axes (binomial, at the target) is marked `?`, not
// `!`: on 300 boots 0.99 within 3 sigma is 0.0033 either way.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "model/calibrator.h"
#include "tools/compare/families.h"

// tools/compare-calibrator --option: CalibratorOptions fields set in `o`.
#ifndef COMPARE_OPTIONS
#define COMPARE_OPTIONS
#endif

namespace {
enum class Mark { Met, Noise, Missed, NotTarget };

// A share of `n` axes against its target band [lo, hi].
Mark share_mark(double share, double lo, double hi, int n, bool target) {
    if (!target) return Mark::NotTarget;
    if (share >= lo && share <= hi) return Mark::Met;
    const double edge = share < lo ? lo : hi;
    const double se = std::sqrt(edge * (1 - edge) / std::max(n, 1));
    return std::abs(share - edge) < 2 * se ? Mark::Noise : Mark::Missed;
}

const char* sign(Mark m) { return m == Mark::Missed ? "!" : m == Mark::Noise ? "?" : " "; }

struct Tally {
    int missed = 0, noise = 0, cells = 0;
    void add(Mark m) {
        if (m == Mark::NotTarget) return;
        ++cells;
        missed += m == Mark::Missed;
        noise += m == Mark::Noise;
    }
};
}  // namespace

int main() {
    using namespace gyrod;
    constexpr double kTimes[] = {0.5, 1, 2, 3, 10, 60};
    constexpr int kT = 6;
    constexpr bool kSigmaTarget[kT] = {true, true, false, true, true, true};
    constexpr bool kRmsTarget[kT] = {true, true, true, true, false, false};
    struct Sums {
        double within1[kT] = {}, within3[kT] = {}, served2[kT] = {}, mean2[kT] = {}, prior2[kT] = {};
        int scored[kT] = {};  // axes scored at each time (a shorter boot has none late)
        int boots = 0;
        double calibrated_s = 0;
    } sums[compare::kFamilyCount];
    compare::BootHeader h;
    while (std::fread(&h, sizeof h, 1, stdin) == 1) {
        if (h.family < 0 || h.family >= compare::kFamilyCount) return 1;
        Sums& S = sums[h.family];
        BiasPrior prior;
        prior.valid = h.prior_valid != 0;
        for (int a = 0; a < 3; ++a) {
            prior.bias_rad_s[a] = h.prior_bias_rad_s[a];
            prior.sigma_rad_s[a] = h.prior_sigma_rad_s[a];
        }
        CalibratorOptions o;
        o.bias_instability_rad_s = h.bias_instability_rad_s;
        o.rrw_rad_s_sqrt_s = h.rrw_rad_s_sqrt_s;
        COMPARE_OPTIONS
        Calibrator cal(o, compare::kRateHz, prior);
        Vec3 sum = Vec3::Zero();
        double calibrated_at = -1;
        for (int i = 1, k = 0; i <= h.samples; ++i) {
            compare::SampleRecord r;
            if (std::fread(&r, sizeof r, 1, stdin) != 1) return 1;
            ImuSample s;
            s.t_ns = r.t_ns;
            s.accel_t_ns = r.accel_t_ns;
            s.temp_c = r.temp_c;
            s.has_accel = r.has_accel != 0;
            s.has_temp = r.has_temp != 0;
            for (int a = 0; a < 3; ++a) {
                s.gyro_rad_s[a] = r.gyro_rad_s[a];
                s.accel_m_s2[a] = r.accel_m_s2[a];
            }
            cal.update(s);
            sum += s.gyro_rad_s;
            const double t_s = i / compare::kRateHz;
            if (calibrated_at < 0 && cal.estimate().state == CalState::Calibrated) calibrated_at = t_s;
            if (k >= kT || t_s + 1e-9 < kTimes[k]) continue;
            const BiasEstimate& e = cal.estimate();
            for (int a = 0; a < 3; ++a) {
                const double err = e.bias_rad_s[a] - r.true_bias_rad_s[a];
                const double err_mean = sum[a] / i - r.true_bias_rad_s[a];
                const double err_prior = prior.bias_rad_s[a] - r.true_bias_rad_s[a];
                S.within1[k] += std::abs(err) <= e.sigma_rad_s[a];
                S.within3[k] += std::abs(err) <= 3 * e.sigma_rad_s[a];
                S.served2[k] += err * err;
                S.mean2[k] += err_mean * err_mean;
                S.prior2[k] += err_prior * err_prior;
            }
            S.scored[k] += 3;
            ++k;
        }
        ++S.boots;
        S.calibrated_s += calibrated_at;
    }
    Tally t1, t3, t_ratio;
    std::printf("prior transient  ");
    for (double t : kTimes) std::printf(" | T %4.1f s: 1/3 sigma  ratio", t);
    std::printf(" | calibrated\n");
    for (int f = 0; f < compare::kFamilyCount; ++f) {
        const Sums& S = sums[f];
        if (S.boots == 0) continue;
        const compare::PriorKind& pk = compare::prior_of(f);
        const compare::TransientKind& tk = compare::transient_of(f);
        std::printf("%-5s %-11s", pk.name, tk.name);
        for (int k = 0; k < kT; ++k) {
            if (S.scored[k] == 0) {
                std::printf(" | %-20s", "-");
                continue;
            }
            const double w1 = S.within1[k] / S.scored[k], w3 = S.within3[k] / S.scored[k];
            const bool good_prior = pk.sigma_in_1s > 0 && pk.sigma_in_1s < 1;
            const double best = good_prior ? std::min(S.mean2[k], S.prior2[k]) : S.mean2[k];
            const double ratio = std::sqrt(S.served2[k] / best);
            const Mark m1 = share_mark(w1, 0.6, 0.8, S.scored[k], kSigmaTarget[k]),
                       m3 = share_mark(w3, 0.99, 1.0, S.scored[k], kSigmaTarget[k]);
            const Mark m_ratio =
                tk.sigmas > 0 && kRmsTarget[k] ? (ratio > 1.2 ? Mark::Missed : Mark::Met) : Mark::NotTarget;
            t1.add(m1);
            t3.add(m3);
            t_ratio.add(m_ratio);
            std::printf(" | %.2f%s/%.3f%s  %5.2fx%s", w1, sign(m1), w3, sign(m3), ratio, sign(m_ratio));
        }
        std::printf(" | %.2f s\n", S.calibrated_s / S.boots);
    }
    std::printf(
        "outside issue 27's targets (!; ? within two standard errors of it): within 1 sigma not 0.60-0.80: %d "
        "(? %d) of %d cells; within 3 sigma below 0.99: %d (? %d) of %d; a transient's RMS over 1.2x the better of "
        "prior and plain mean: %d of %d\n",
        t1.missed, t1.noise, t1.cells, t3.missed, t3.noise, t3.cells, t_ratio.missed, t_ratio.cells);
    // A calibrator not told a boot's settling family can serve a sigma
    // honest over a mix of them: each prior's boots pooled over every
    // transient kind, each kind weighed by its boots (equal here).
    Tally mix1, mix3;
    for (const compare::PriorKind& pk : compare::kPriors) {
        const int first = int(&pk - compare::kPriors) * compare::kTransientCount;  // families are prior-major
        Sums M;
        for (int f = first; f < first + compare::kTransientCount; ++f) {
            const Sums& S = sums[f];
            for (int k = 0; k < kT; ++k) {
                M.within1[k] += S.within1[k];
                M.within3[k] += S.within3[k];
                M.scored[k] += S.scored[k];
            }
        }
        std::printf("%-5s %-11s", pk.name, "mix");
        for (int k = 0; k < kT; ++k) {
            if (M.scored[k] == 0) {
                std::printf(" | %-20s", "-");
                continue;
            }
            const double w1 = M.within1[k] / M.scored[k], w3 = M.within3[k] / M.scored[k];
            const Mark m1 = share_mark(w1, 0.6, 0.8, M.scored[k], kSigmaTarget[k]),
                       m3 = share_mark(w3, 0.99, 1.0, M.scored[k], kSigmaTarget[k]);
            mix1.add(m1);
            mix3.add(m3);
            std::printf(" | %.2f%s/%.3f%s        ", w1, sign(m1), w3, sign(m3));
        }
        std::printf(" |\n");
    }
    std::printf(
        "over the mix of transient kinds: within 1 sigma not 0.60-0.80: %d (? %d) of %d cells; within 3 sigma below "
        "0.99: %d (? %d) of %d\n",
        mix1.missed, mix1.noise, mix1.cells, mix3.missed, mix3.noise, mix3.cells);
    return 0;
}
