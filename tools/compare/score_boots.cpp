// Reads write_boots' stream, runs the Calibrator this is built against, and
// prints per family and time after power-up: the share of errors within 1
// and 3 sigma, the RMS error over the better of the prior alone and the plain
// mean since power-up, and the mean time to `calibrated`.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "model/calibrator.h"
#include "tools/compare/families.h"

// tools/compare-calibrator --option: CalibratorOptions fields set in `o`.
#ifndef COMPARE_OPTIONS
#define COMPARE_OPTIONS
#endif

int main() {
    using namespace gyrod;
    constexpr double kTimes[] = {0.5, 1, 2, 3, 10, 60};
    constexpr int kT = 6;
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
    int off1 = 0, off3 = 0, off_ratio = 0, cells = 0;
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
            const bool o1 = w1 < 0.6 || w1 > 0.8, o3 = w3<0.99, o_ratio = tk.sigmas> 0 && ratio > 1.2;
            off1 += o1;
            off3 += o3;
            off_ratio += o_ratio;
            ++cells;
            std::printf(" | %.2f%s/%.3f%s  %5.2fx%s", w1, o1 ? "!" : " ", w3, o3 ? "!" : " ", ratio,
                        o_ratio ? "!" : " ");
        }
        std::printf(" | %.2f s\n", S.calibrated_s / S.boots);
    }
    std::printf(
        "outside issue 27's targets (!), of %d cells each: within 1 sigma not 0.60-0.80: %d; within 3 sigma below "
        "0.99: %d; a transient's RMS over 1.2x the better of prior and plain mean: %d\n",
        cells, off1, off3, off_ratio);
    // A calibrator not told a boot's settling family can serve a sigma
    // honest over a mix of them: each prior's boots pooled over every
    // transient kind, each kind weighed by its boots (equal here).
    int mix_off1 = 0, mix_off3 = 0, mix_cells = 0;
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
            const bool o1 = w1 < 0.6 || w1 > 0.8, o3 = w3 < 0.99;
            mix_off1 += o1;
            mix_off3 += o3;
            ++mix_cells;
            std::printf(" | %.2f%s/%.3f%s        ", w1, o1 ? "!" : " ", w3, o3 ? "!" : " ");
        }
        std::printf(" |\n");
    }
    std::printf(
        "over the mix of transient kinds, of %d cells: within 1 sigma not 0.60-0.80: %d; within 3 sigma below "
        "0.99: %d\n",
        mix_cells, mix_off1, mix_off3);
    return 0;
}
