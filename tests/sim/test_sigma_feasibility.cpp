// How much of issue 27's targets a calibrator can meet when it is not told
// which settling transient, if any, a boot has. The measure is an oracle that
// knows the white noise's level and the prior's (honest, but in one printed
// variant), gets every sample from power-up on, and weighs templates of the
// transient, each with an amplitude it does not know (a normal of the
// families' 3 sigmas of a 1 s mean). Two banks of templates:
// - the families': each family's shape at its nominal onset, duration and time
//   constant (a boot's are spread by 20 %), one hypothesis each;
// - the calibrator's own model: the data of the first 1.5 s carry one offset
//   (the early-offset mixture, of the 2 sigmas it assumes).
// It serves the Bayes posterior over clean and the templates, as one normal
// widened to the mixture's 99 % point as the calibrator widens its own, at a
// belief in transients that is swept: a calibrator may pick it by prior and
// time, not by family. Not a proof for every calibrator: told each boot's
// exact timing, such an oracle meets most cells; but these know more than a
// calibrator can (the noise, an honest prior, every sample). The target, for
// each family at one belief: within 1 sigma 0.60-0.80, within 3 at least 0.99,
// and an RMS error within 1.2x the better of the prior alone and the plain
// mean (issue 27's part 2; 1.05x for clean boots, as
// tests/sim/test_estimation.cpp holds the calibrator to).
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "model/base/rng.h"
#include "model/calibrator.h"
#include "model/gyro_sim.h"
#include "support/sim_boots.h"
#include "support/test_support.h"

using namespace gyrod;

namespace sigma_feasibility {

constexpr double kArw = 1e-3;  // sigma of a 1 s mean (rad/s), as tools/compare/families.h
constexpr double kRateHz = 100;
constexpr double kTimes[] = {0.5, 1, 2, 3, 10};
constexpr int kT = 5;
// The oracle's belief, before any data, that a boot has some transient,
// shared evenly by the families (-).
constexpr double kBeliefs[] = {0.003, 0.01, 0.03, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 0.97, 0.99};
constexpr int kB = int(sizeof kBeliefs / sizeof kBeliefs[0]);
constexpr double kTauS = 0.3;  // the sim's typical settling time constant (s)

struct Family {
    const char* name;
    TransientShape shape;
    double onset_s, duration_s;
};
// Clean, then tools/compare/families.h's transient families, each of 3 sigmas
// of a 1 s mean.
constexpr Family kFamilies[] = {
    {"none", TransientShape::Exponential, 0, 0},     {"exp", TransientShape::Exponential, 0, 0.5},
    {"bump0/.2", TransientShape::Bump, 0, 0.2},      {"bump.25/.5", TransientShape::Bump, 0.25, 0.5},
    {"bump.5/.8", TransientShape::Bump, 0.5, 0.8},   {"step0/.2", TransientShape::Step, 0, 0.2},
    {"step.25/.5", TransientShape::Step, 0.25, 0.5}, {"step.5/.8", TransientShape::Step, 0.5, 0.8}};
constexpr int kF = int(sizeof kFamilies / sizeof kFamilies[0]);
struct Prior {
    const char* name;
    double sigma_in_1s;     // 0: none
    double overconfidence;  // the prior's true error over the sigma it states (-)
};
// The last is printed, not judged: tools/compare's good prior, about the
// turn-on bias, against a truth that the sim's flicker moves by 0.18 sigmas
// more, is about 1.2x overconfident.
constexpr Prior kPriors[] = {{"none", 0, 1}, {"weak", 10, 1}, {"good", 0.3, 1}, {"good1.2x", 0.3, 1.2}};
constexpr int kJudgedPriors = 3;

// A family's shape, as GyroSimulator draws it (its factor on the amplitude):
// at the nominal onset, duration and time constant for the oracle's
// templates, at a boot's own for its data.
double shape(TransientShape kind, double onset_s, double duration_s, double tau_s, double t_s) {
    switch (kind) {
        case TransientShape::Exponential: return std::exp(-t_s / tau_s);
        case TransientShape::Bump: {
            const double x = (t_s - onset_s) / duration_s;
            return x > 0 && x < 1 ? 0.5 * (1.0 - std::cos(2.0 * std::numbers::pi * x)) : 0.0;
        }
        case TransientShape::Step: {
            const double after = t_s - onset_s - duration_s;
            if (t_s < onset_s) return 0.0;
            return after <= 0 ? 1.0 : std::exp(-after / tau_s);
        }
    }
    return 0.0;
}

// A bank of templates of the transient (the oracle's hypotheses besides clean).
enum class Bank { Families, EarlyOffset };
constexpr int kMaxTemplates = kF - 1;
// The calibrator's own: its split (s) and the offset it assumes (sigmas of a 1 s mean).
const double kEarlyS = CalibratorOptions{}.transient_settle_s;
const double kEarlySigmas = CalibratorOptions{}.transient_sigmas;

int template_count(Bank bank) { return bank == Bank::Families ? kF - 1 : 1; }
double template_at(Bank bank, int j, double t_s) {
    if (bank == Bank::EarlyOffset) return t_s <= kEarlyS ? 1.0 : 0.0;
    const Family& f = kFamilies[j + 1];
    return shape(f.shape, f.onset_s, f.duration_s, kTauS, t_s);
}
double template_amplitude_sigmas(Bank bank) { return bank == Bank::Families ? 3.0 : kEarlySigmas; }

// Per axis, the sums of the samples y (bias taken out) and of each template
// h that the hypotheses' likelihoods and estimates need.
struct Sums {
    double n = 0, y = 0;
    double h[kMaxTemplates] = {}, hh[kMaxTemplates] = {}, hy[kMaxTemplates] = {};
};

struct Hypothesis {
    double log_likelihood, mean, var;  // of the offset now, bias plus transient (rad/s, rad^2/s^2)
};

// Template j's hypothesis (j < 0: clean): y = b + a h_j + white noise, with
// b ~ N(prior_mean, prior_var) (flat if prior_var <= 0) and a ~ N(0,
// amplitude_var); the offset now is b + a h_j(now). The log likelihood
// leaves out what all hypotheses share.
Hypothesis hypothesis(const Sums& s, int j, double h_now, double amplitude_var, double prior_mean, double prior_var,
                      double noise_var) {
    const double ib = prior_var > 0 ? 1 / prior_var : 0;
    const double L00 = s.n / noise_var + ib, r0 = s.y / noise_var + ib * prior_mean;
    if (j < 0) return {0.5 * r0 * r0 / L00 - 0.5 * std::log(L00), r0 / L00, 1 / L00};
    const double L01 = s.h[j] / noise_var, L11 = s.hh[j] / noise_var + 1 / amplitude_var, r1 = s.hy[j] / noise_var;
    const double det = L00 * L11 - L01 * L01;
    const double C00 = L11 / det, C01 = -L01 / det, C11 = L00 / det;
    const double b = C00 * r0 + C01 * r1, a = C01 * r0 + C11 * r1;
    return {0.5 * (r0 * b + r1 * a) - 0.5 * std::log(det * amplitude_var), b + a * h_now,
            C00 + 2 * h_now * C01 + h_now * h_now * C11};
}

// The sigma served for a mixture of normals about its mean (m relative to
// it): the moments', or wider where 1 % of the mixture lies beyond 2.58 of
// them, as the calibrator serves its own mixtures. Newton's steps on the
// tail's share, kept inside a bracket.
double served_sigma(const double* w_all, const double* m_all, const double* v_all, int n_all) {
    double w[kMaxTemplates + 1], m[kMaxTemplates + 1], s[kMaxTemplates + 1], moments = 0;
    int n = 0;
    for (int i = 0; i < n_all; ++i) {
        moments += w_all[i] * (v_all[i] + m_all[i] * m_all[i]);
        if (w_all[i] > 1e-7) w[n] = w_all[i], m[n] = m_all[i], s[n++] = std::sqrt(v_all[i]);
    }
    moments = std::sqrt(moments);
    constexpr double kZ99 = 2.5758293035489;
    const auto excess = [&](double q, double* slope) {  // share beyond +-q, less 1 %
        double t = -0.01, d = 0;
        for (int i = 0; i < n; ++i) {
            const double u = (q - m[i]) / s[i], v = (q + m[i]) / s[i];
            t += w[i] * 0.5 * (std::erfc(u / std::numbers::sqrt2) + std::erfc(v / std::numbers::sqrt2));
            d -= w[i] * (std::exp(-0.5 * u * u) + std::exp(-0.5 * v * v)) / (s[i] * std::sqrt(2 * std::numbers::pi));
        }
        *slope = d;
        return t;
    };
    double slope = 0, lo = kZ99 * moments;
    double f = excess(lo, &slope);
    if (n < 2 || f <= 0) return moments;
    double hi = 2 * lo;
    while (excess(hi, &slope) > 0) hi *= 2;
    double q = lo;
    for (int i = 0; i < 50 && hi - lo > 1e-6 * hi; ++i) {
        double next = slope < 0 ? q - f / slope : 0.5 * (lo + hi);
        if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
        q = next;
        f = excess(q, &slope);
        (f > 0 ? lo : hi) = q;
        if (std::abs(f) < 1e-7) break;
    }
    return q / kZ99;
}

struct Coverage {
    double within1 = 0, within3 = 0;
    double ratio = 0;  // RMS error over the better of the prior alone and the plain mean's
};

// Per time, belief and family of the data.
struct Table {
    Coverage c[kT][kB][kF];
    double served2[kT][kB][kF] = {}, mean2[kT][kF] = {}, prior2[kT][kF] = {};
    int axes = 0;
};

Table run(Bank bank, const Prior& prior_kind, int boots) {
    Table table;
    const double noise_var = kArw * kArw * kRateHz;  // per sample
    const double prior_sigma = prior_kind.sigma_in_1s * kArw;
    const double amplitude_sigma = template_amplitude_sigmas(bank) * kArw;
    const double amplitude_var = amplitude_sigma * amplitude_sigma;
    const int templates = template_count(bank), hypotheses = templates + 1;
    for (int boot = 0; boot < boots; ++boot) {
        // The families' transients on this boot as the simulator draws them
        // (amplitude, onset, duration, time constant); the noise is the
        // oracle's own white noise, the same for every family of the boot.
        Vec3 amplitude[kF];
        double onset_s[kF], duration_s[kF], tau_s[kF];
        BiasPrior prior;
        Vec3 turn_on = Vec3::Zero();
        for (int f = 0; f < kF; ++f) {
            SimConfig c;
            c.seed = 5150;
            c.boot = uint32_t(boot);
            c.rate_hz = kRateHz;
            c.error.arw_rad_s_sqrt_hz = kArw;
            c.error.transient_rad_s = 3 * kArw;
            c.error.transient_shape = kFamilies[f].shape;
            c.error.transient_onset_s = kFamilies[f].onset_s;
            c.error.transient_duration_s = f > 0 ? kFamilies[f].duration_s : 0.5;
            const GyroSimulator sim(c);
            amplitude[f] = f > 0 ? sim.transient_rad_s() : Vec3::Zero();
            onset_s[f] = sim.transient_onset_s();
            duration_s[f] = sim.transient_duration_s();
            tau_s[f] = sim.transient_tau_s();
            if (f == 0) {
                prior = test::prior_about_truth(sim, prior_kind.overconfidence * prior_sigma, 31);
                turn_on = sim.turn_on_bias();
            }
        }
        Rng noise(mix_seed(0xfea5, uint64_t(boot)));
        Sums sums[kF][3];         // per family of the data, per axis
        double now[kF][3] = {};   // each family's transient at the last sample (rad/s)
        double h[kMaxTemplates];  // the templates at the last sample
        for (int i = 1, k = 0; k < kT; ++i) {
            const double t_s = double(i - 1) / kRateHz;
            for (int j = 0; j < templates; ++j) h[j] = template_at(bank, j, t_s);
            for (int f = 0; f < kF; ++f) {
                const double g = shape(kFamilies[f].shape, onset_s[f], duration_s[f], tau_s[f], t_s);
                for (int a = 0; a < 3; ++a) now[f][a] = amplitude[f][a] * g;
            }
            for (int a = 0; a < 3; ++a) {
                const double w = noise.normal(0, std::sqrt(noise_var));
                for (int f = 0; f < kF; ++f) {
                    Sums& S = sums[f][a];
                    const double y = w + now[f][a];
                    S.n += 1;
                    S.y += y;
                    for (int j = 0; j < templates; ++j) {
                        S.h[j] += h[j];
                        S.hh[j] += h[j] * h[j];
                        S.hy[j] += h[j] * y;
                    }
                }
            }
            if (double(i) / kRateHz + 1e-9 < kTimes[k]) continue;
            const double pv = prior.valid ? prior_sigma * prior_sigma : 0;
            for (int a = 0; a < 3; ++a) {
                const double pm = prior.valid ? prior.bias_rad_s[a] - turn_on[a] : 0;
                for (int f = 0; f < kF; ++f) {
                    const Sums& S = sums[f][a];
                    const double err_mean = S.y / S.n - now[f][a], err_prior = pm - now[f][a];
                    table.mean2[k][f] += err_mean * err_mean;
                    table.prior2[k][f] += err_prior * err_prior;
                    Hypothesis hyp[kMaxTemplates + 1];  // clean first
                    for (int j = 0; j < hypotheses; ++j)
                        hyp[j] = hypothesis(S, j - 1, j > 0 ? h[j - 1] : 0, amplitude_var, pm, pv, noise_var);
                    for (int b = 0; b < kB; ++b) {
                        double lw[kMaxTemplates + 1], w[kMaxTemplates + 1], m[kMaxTemplates + 1], v[kMaxTemplates + 1],
                            top = -1e300, z = 0, mean = 0;
                        for (int j = 0; j < hypotheses; ++j) {
                            const double p = j == 0 ? 1 - kBeliefs[b] : kBeliefs[b] / templates;
                            lw[j] = std::log(p) + hyp[j].log_likelihood;
                            top = std::max(top, lw[j]);
                        }
                        for (int j = 0; j < hypotheses; ++j) z += w[j] = std::exp(lw[j] - top);
                        for (int j = 0; j < hypotheses; ++j) mean += (w[j] /= z) * hyp[j].mean;
                        for (int j = 0; j < hypotheses; ++j) {
                            m[j] = hyp[j].mean - mean;
                            v[j] = hyp[j].var;
                        }
                        const double sigma = served_sigma(w, m, v, hypotheses);
                        const double err = std::abs(mean - now[f][a]);
                        Coverage& c = table.c[k][b][f];
                        c.within1 += err <= sigma ? 1 : 0;
                        c.within3 += err <= 3 * sigma ? 1 : 0;
                        table.served2[k][b][f] += err * err;
                    }
                }
            }
            ++k;
        }
        table.axes += 3;
    }
    const bool good_prior = prior_kind.sigma_in_1s > 0 && prior_kind.sigma_in_1s < 1;
    for (int k = 0; k < kT; ++k)
        for (int b = 0; b < kB; ++b)
            for (int f = 0; f < kF; ++f) {
                Coverage& c = table.c[k][b][f];
                c.within1 /= table.axes;
                c.within3 /= table.axes;
                const double best = good_prior ? std::min(table.mean2[k][f], table.prior2[k][f]) : table.mean2[k][f];
                c.ratio = std::sqrt(table.served2[k][b][f] / best);
            }
    return table;
}

// Clean boots may cost 5 % of RMS (tests/sim/test_estimation.cpp), a
// transient's 20 % (issue 27's part 2).
double ratio_allowed(int family) { return family == 0 ? 1.05 : 1.2; }

bool meets(const Coverage& c, int family) {
    return c.within1 >= 0.60 && c.within1 <= 0.80 && c.within3 >= 0.99 && c.ratio <= ratio_allowed(family);
}

// How far a family is from the target (0: met).
double shortfall(const Coverage& c, int family) {
    const double band = c.within1 < 0.60 ? 0.60 - c.within1 : c.within1 > 0.80 ? c.within1 - 0.80 : 0.0;
    return band + std::max(0.0, 0.99 - c.within3) + std::max(0.0, c.ratio - ratio_allowed(family));
}

// The least miss over beliefs of the worst family, and the belief that has it.
double least_miss(const Table& table, int k, int* belief) {
    double least = 1e9;
    for (int b = 0; b < kB; ++b) {
        double worst = 0;
        for (int f = 0; f < kF; ++f) worst = std::max(worst, shortfall(table.c[k][b][f], f));
        if (worst < least) least = worst, *belief = b;
    }
    return least;
}

// Both oracles meet every family's target at one belief from 10 s after
// power-up on with any prior (belief 0.2 to 0.3), and from 3 s on with a
// good one: there a miss of the calibrator's (tools/compare-calibrator) is
// its own. Before, neither does at any belief, by 0.056 to 0.99. At 0.5 and
// 1 s a transient is still in progress (bump.25/.5, bump.5/.8; with a good
// prior the clean boots are too wide wherever those are covered). At 2 and
// 3 s the longest held step, step.5/.8, stays short of 3 sigma, or covering
// it costs the clean boots their RMS or their width. With a good prior 1.2x
// overconfident, as tools/compare's is, they miss at 3 and 10 s as well
// (0.006 to 0.012, the clean boots 0.978 to 0.987 within 3 sigma).
TEST_CASE("sigma: what an oracle not told the family can meet of issue 27's targets", "[sim][sigma][feasibility]") {
    const int boots = test::sweep_size(300);
    const bool judged = test::judges_sweep();
    std::printf(
        "per family, within 1 / 3 sigma and the RMS ratio at the belief in transients where the worst family\n"
        "misses least (! = missed; miss = that family's distance from the target), for two oracles:\n"
        "told the families' nominal shapes, and the calibrator's own early-offset model\n");
    constexpr int kPriorsN = int(sizeof kPriors / sizeof kPriors[0]);
    double least[2][kPriorsN][kT];
    for (const Bank bank : {Bank::Families, Bank::EarlyOffset})
        for (int p = 0; p < kPriorsN; ++p) {
            const Prior& prior = kPriors[p];
            const Table table = run(bank, prior, boots);
            for (int k = 0; k < kT; ++k) {
                int best = 0;
                least[int(bank)][p][k] = least_miss(table, k, &best);
                std::printf(
                    "%-8s %-8s prior %4.1f s, belief %.3f, miss %.3f:", bank == Bank::Families ? "families" : "early",
                    prior.name, kTimes[k], kBeliefs[best], least[int(bank)][p][k]);
                for (int f = 0; f < kF; ++f) {
                    const Coverage& c = table.c[k][best][f];
                    std::printf(" %s %.2f/%.3f %.2fx%s", kFamilies[f].name, c.within1, c.within3, c.ratio,
                                meets(c, f) ? "" : "!");
                }
                std::printf("\n");
            }
        }
    if (!judged) return;
    for (const Bank bank : {Bank::Families, Bank::EarlyOffset})
        for (int p = 0; p < kJudgedPriors; ++p)
            for (int k = 0; k < kT; ++k) {
                const bool good = kPriors[p].sigma_in_1s > 0 && kPriors[p].sigma_in_1s < 1;
                const bool feasible = kTimes[k] >= 10 || (good && kTimes[k] >= 3);
                INFO((bank == Bank::Families ? "families' shapes, " : "early offset, ")
                     << kPriors[p].name << " prior at " << kTimes[k] << " s: least miss " << least[int(bank)][p][k]);
                // 1 axis of 900 is 0.0011: met means within 2 of the target,
                // missed more than 10 beyond it.
                if (feasible)
                    CHECK(least[int(bank)][p][k] <= 0.0025);
                else
                    CHECK(least[int(bank)][p][k] > 0.011);
            }
}

}  // namespace sigma_feasibility
