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
// exact timing, such an oracle met most cells at a belief chosen per cell
// (a scratch run, coverage only); but these know more than a calibrator
// can (the noise, an honest prior, every sample). The target, for each
// family at one belief: within 1 sigma 0.60-0.80, within 3 at least 0.99,
// and an RMS error within 1.2x the better of the prior alone and the plain
// mean (issue 27's part 2; 1.05x for clean boots, as
// tests/sim/test_estimation.cpp holds the calibrator to).
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>

#include "model/base/rng.h"
#include "model/calibrator.h"
#include "model/estimators.h"
#include "model/gyro_sim.h"
#include "support/sim_boots.h"
#include "support/test_support.h"
#include "tools/compare/families.h"

using namespace gyrod;

namespace sigma_feasibility {

using compare::kArw;  // sigma of a 1 s mean (rad/s)
using compare::kRateHz;
constexpr double kTimes[] = {0.5, 1, 2, 3, 10};
constexpr int kT = 5;
// The oracle's belief, before any data, that a boot has some transient,
// shared evenly by the families (-).
constexpr double kBeliefs[] = {0.003, 0.01, 0.03, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 0.97, 0.99};
constexpr int kB = int(sizeof kBeliefs / sizeof kBeliefs[0]);
constexpr double kTauS = 0.3;  // the sim's typical settling time constant (s)

// The families compare-calibrator scores: clean first, then the transients.
using compare::kTransients;
constexpr int kF = compare::kTransientCount;
static_assert(kTransients[0].sigmas == 0, "the clean family comes first");
constexpr double kFamilySigmas = 3;  // every transient family's amplitude (sigmas of a 1 s mean)
constexpr bool every_transient_is(double sigmas) {
    for (int f = 1; f < kF; ++f)
        if (kTransients[f].sigmas != sigmas) return false;
    return true;
}
static_assert(every_transient_is(kFamilySigmas), "the families' template amplitude is theirs");
TransientShape shape_of(int family) { return TransientShape(kTransients[family].shape); }
struct Prior {
    compare::PriorKind kind;
    double overconfidence;  // the prior's true error over the sigma it states (-)
    bool good() const { return kind.sigma_in_1s > 0 && kind.sigma_in_1s < 1; }
};
// compare-calibrator's priors, and last, printed, not judged, its good prior
// as it is against the truth: built about the turn-on bias, which the sim's
// flicker moves by 0.18 sigmas more, it is about 1.2x overconfident.
constexpr int kJudgedPriors = int(sizeof compare::kPriors / sizeof compare::kPriors[0]);
const Prior kPriors[] = {{compare::kPriors[0], 1},
                         {compare::kPriors[1], 1},
                         {compare::kPriors[2], 1},
                         {{"good1.2x", compare::kPriors[2].sigma_in_1s}, 1.2}};
constexpr int kPriorsN = kJudgedPriors + 1;

// A bank of templates of the transient (the oracle's hypotheses besides clean).
enum class Bank { Families, EarlyOffset };
constexpr int kMaxTemplates = kF - 1;
// The calibrator's own: its split (s) and the offset it assumes (sigmas of a 1 s mean).
const double kEarlyS = CalibratorOptions{}.transient_settle_s;
const double kEarlySigmas = CalibratorOptions{}.transient_sigmas;

int template_count(Bank bank) { return bank == Bank::Families ? kF - 1 : 1; }
double template_at(Bank bank, int j, double t_s) {
    if (bank == Bank::EarlyOffset) return t_s <= kEarlyS ? 1.0 : 0.0;
    const compare::TransientKind& f = kTransients[j + 1];
    return transient_shape_factor(shape_of(j + 1), f.onset_s, f.duration_s, kTauS, t_s);  // nominal
}
double template_amplitude_sigmas(Bank bank) { return bank == Bank::Families ? kFamilySigmas : kEarlySigmas; }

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
    const double prior_sigma = prior_kind.kind.sigma_in_1s * kArw;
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
            c.error.transient_rad_s = kTransients[f].sigmas * kArw;
            c.error.transient_shape = shape_of(f);
            c.error.transient_onset_s = kTransients[f].onset_s;
            c.error.transient_duration_s = kTransients[f].duration_s;
            const GyroSimulator sim(c);
            amplitude[f] = sim.transient_rad_s();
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
                const double g = transient_shape_factor(shape_of(f), onset_s[f], duration_s[f], tau_s[f], t_s);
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
                        double moments = 0;
                        for (int j = 0; j < hypotheses; ++j) {
                            m[j] = hyp[j].mean;
                            v[j] = hyp[j].var;
                            moments += w[j] * (v[j] + (m[j] - mean) * (m[j] - mean));
                        }
                        // One normal, widened to the mixture's 99 % point as the calibrator serves its own.
                        const double sigma =
                            std::max(std::sqrt(moments), mixture_sigma_99(w, m, v, hypotheses, mean, moments));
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
    for (int k = 0; k < kT; ++k)
        for (int b = 0; b < kB; ++b)
            for (int f = 0; f < kF; ++f) {
                Coverage& c = table.c[k][b][f];
                c.within1 /= table.axes;
                c.within3 /= table.axes;
                const double best =
                    prior_kind.good() ? std::min(table.mean2[k][f], table.prior2[k][f]) : table.mean2[k][f];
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
                    prior.kind.name, kTimes[k], kBeliefs[best], least[int(bank)][p][k]);
                for (int f = 0; f < kF; ++f) {
                    const Coverage& c = table.c[k][best][f];
                    std::printf(" %s %.2f/%.3f %.2fx%s", kTransients[f].name, c.within1, c.within3, c.ratio,
                                meets(c, f) ? "" : "!");
                }
                std::printf("\n");
            }
        }
    if (!judged) return;
    for (const Bank bank : {Bank::Families, Bank::EarlyOffset})
        for (int p = 0; p < kJudgedPriors; ++p)
            for (int k = 0; k < kT; ++k) {
                const bool feasible = kTimes[k] >= 10 || (kPriors[p].good() && kTimes[k] >= 3);
                INFO((bank == Bank::Families ? "families' shapes, " : "early offset, ")
                     << kPriors[p].kind.name << " prior at " << kTimes[k] << " s: least miss "
                     << least[int(bank)][p][k]);
                // 1 axis of 900 is 0.0011: met means within 2 of the target,
                // missed more than 10 beyond it.
                if (feasible)
                    CHECK(least[int(bank)][p][k] <= 0.0025);
                else
                    CHECK(least[int(bank)][p][k] > 0.011);
            }
}

}  // namespace sigma_feasibility
