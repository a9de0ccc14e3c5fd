// A device's own boots teach the calibrator how its settling goes: each
// boot's settling profile goes into the history, and where the boots' stand
// beyond the exponential modelled the next boots take the shape they show;
// each boot's Bayes factor for an offset beyond the model goes in too, and
// the next boots start from the Beta posterior of early_offset_probability.
// Devices of one settling family, each booted twelve times with the prior
// its earlier boots leave, as gyrod keeps them: also where issue 27's sigma
// targets are judged with a prior the device's own boots made, not one drawn
// about the truth. A linear estimate told the true covariance of a
// wandering bump's bins shows what one component of it loses (nothing that
// matters) and what is within reach; and devices that settle as modelled
// show how seldom noise alone teaches a shape, boot by boot.
#include <Eigen/Dense>
#include <cassert>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <span>

#include "model/calibrator.h"
#include "model/gyro_sim.h"
#include "model/prior.h"
#include "support/test_support.h"

using namespace gyrod;

namespace learned_settling {

constexpr double kArw = 1e-3;  // sigma of a 1 s mean (rad/s)
constexpr double kRateHz = 100;
constexpr int kDevices = 40;
constexpr int kBoots = 12;
constexpr int kFirstScored = 6;  // boots from this index on are scored: the history has taught what it can
constexpr double kBootS = 10.0;  // still time of each boot, whose end is stored (s)
constexpr double kTimes[] = {0.4, 0.5, 1, 2, 3, 10};
constexpr int kT = 6;
constexpr int kAt04 = 0, kAt05 = 1, kAt1 = 2, kAt3 = 4, kAt10 = 5;  // indices of kTimes

struct Settling {
    const char* name;
    double sigmas;  // amplitude in 1 s sigmas (0: none)
    TransientShape shape;
    double onset_s, duration_s;
};

struct Score {
    static constexpr int kMaxT = 8;
    double within1[kMaxT] = {}, within3[kMaxT] = {}, served2[kMaxT] = {}, mean2[kMaxT] = {}, prior2[kMaxT] = {};
    double n = 0;
    double probability_last = 0;  // mean learned probability at the last boot
    double shape_learned = 0;     // share of the scored boots that took a learned settling shape
    // The RMS error served over the better of the prior alone and the plain mean.
    double ratio(int k) const { return std::sqrt(served2[k] / std::min(mean2[k], prior2[k])); }
};

SimConfig device(const Settling& f, int d, int boot) {
    SimConfig c;
    c.seed = 7100 + uint64_t(d);
    c.boot = uint32_t(boot);
    c.rate_hz = kRateHz;
    c.error.arw_rad_s_sqrt_hz = kArw;
    c.error.turn_on_repeatability_rad_s = 0.3 * kArw;  // a good prior once a few boots are in
    c.error.rrw_rad_s_sqrt_s = 0;
    c.error.transient_rad_s = f.sigmas * kArw;
    c.error.transient_shape = f.shape;
    c.error.transient_onset_s = f.onset_s;
    c.error.transient_duration_s = f.duration_s;
    c.error.transient_tau_s = 0.3;
    return c;
}

// The families the settling tests score: none, the exponential, two held
// steps and two bumps, each 3 sigmas of a 1 s mean.
const Settling kFamilies[] = {
    {"none", 0, TransientShape::Exponential, 0, 0.5},   {"exp", 3, TransientShape::Exponential, 0, 0.5},
    {"step.25/.5", 3, TransientShape::Step, 0.25, 0.5}, {"step.5/.8", 3, TransientShape::Step, 0.5, 0.8},
    {"bump.5/.8", 3, TransientShape::Bump, 0.5, 0.8},   {"bump.25/.5", 3, TransientShape::Bump, 0.25, 0.5}};

// Scored at each of times (s after power-up, ascending).
Score run(const Settling& f, bool learn, std::span<const double> times = kTimes, const PriorOptions& po = {}) {
    assert(times.size() <= size_t(Score::kMaxT));
    const int n_times = int(times.size());
    Score s;
    const int devices = test::sweep_size(kDevices);
    for (int d = 0; d < devices; ++d) {
        std::vector<BootRecord> history;
        for (int boot = 0; boot < kBoots; ++boot) {
            GyroSimulator sim(device(f, d, boot));
            const BiasPrior prior = prior_from_history(history, po);
            CalibratorOptions o;
            o.bias_instability_rad_s = sim.config().error.bias_instability_rad_s;  // as gyrod passes what sim: knows
            o.rrw_rad_s_sqrt_s = sim.config().error.rrw_rad_s_sqrt_s;
            if (!learn) {
                o.early_offset_assumed_boots = 0;
                o.learn_settling_shape = false;
            }
            Calibrator cal(o, kRateHz, prior);
            if (boot == kBoots - 1) s.probability_last += cal.early_offset_probability() / devices;
            Vec3 sum = Vec3::Zero();
            ImuSample x;
            SimTruth t;
            const int n = int(kBootS * kRateHz);
            for (int i = 1, k = 0; i <= n; ++i) {
                sim.next(x, t);
                cal.update(x);
                sum += x.gyro_rad_s;
                if (boot < kFirstScored || k >= n_times || i < int(std::lround(times[size_t(k)] * kRateHz))) continue;
                const BiasEstimate& e = cal.estimate();
                for (int a = 0; a < 3; ++a) {
                    const double err = e.bias_rad_s[a] - t.bias_rad_s[a];
                    const double err_mean = sum[a] / i - t.bias_rad_s[a];
                    const double err_prior = prior.bias_rad_s[a] - t.bias_rad_s[a];
                    s.within1[k] += std::abs(err) <= e.sigma_rad_s[a];
                    s.within3[k] += std::abs(err) <= 3 * e.sigma_rad_s[a];
                    s.served2[k] += err * err;
                    s.mean2[k] += err_mean * err_mean;
                    s.prior2[k] += err_prior * err_prior;
                }
                ++k;
            }
            if (boot >= kFirstScored) {
                s.n += 3;
                s.shape_learned += cal.settling_shape_learned() ? 1.0 / ((kBoots - kFirstScored) * devices) : 0;
            }
            history.push_back(boot_record(cal.estimate(), kBootS));
        }
    }
    return s;
}

}  // namespace learned_settling

namespace learned_settling {
void print(const Settling& f, bool learn, const Score& s, std::span<const double> times = kTimes) {
    std::printf("%-11s %-7s p %.3f shape %.2f", f.name, learn ? "learned" : "fixed", s.probability_last,
                s.shape_learned);
    for (size_t k = 0; k < times.size(); ++k)
        std::printf(" | %4.2f s %.2f/%.3f %.2fx", times[k], s.within1[k] / s.n, s.within3[k] / s.n, s.ratio(int(k)));
    std::printf("\n");
}
}  // namespace learned_settling

TEST_CASE("a device's boots teach its settling: held steps and wandering bumps served from 0.5 s, clean no worse",
          "[sim][transient]") {
    using namespace learned_settling;
    // Boots 7 to 12 of 40 devices per family; "fixed" is the calibrator
    // learning neither the settling shape nor how often the early data carry
    // an offset (learn_settling_shape off, early_offset_assumed_boots 0), on
    // the same devices.
    const auto& families = kFamilies;
    const bool judged = test::judges_sweep();
    // After a bump, no worse than the exponential.
    const auto no_worse_after_1s = [](const Score& fixed, const Score& learned) {
        for (int k = kAt1 + 1; k < kT; ++k) {
            INFO("at " << kTimes[k] << " s");
            CHECK(learned.within3[k] / learned.n >= fixed.within3[k] / fixed.n - 0.002);
            CHECK(learned.ratio(k) < 1.02 * fixed.ratio(k));
        }
    };
    for (const Settling& f : families) {
        const Score fixed = run(f, false), learned = run(f, true);
        print(f, false, fixed);
        print(f, true, learned);
        if (!judged) continue;
        INFO(f.name);
        const double assumed = CalibratorOptions{}.early_offset_probability;
        if (f.shape == TransientShape::Step) {
            // The held step is the shape its boots taught, not the exponential.
            CHECK(learned.shape_learned > 0.9);
            // Before the settle point too: 1 s after power-up, with the step
            // often still held, the offset in progress is served, its sigma
            // covers it, and issue 27's targets are met.
            CHECK(learned.within3[kAt1] / learned.n > fixed.within3[kAt1] / fixed.n + 0.05);
            CHECK(learned.ratio(kAt1) < fixed.ratio(kAt1));
            CHECK(learned.within1[kAt1] / learned.n >= 0.60);
            CHECK(learned.within1[kAt1] / learned.n <= 0.80);
            CHECK(learned.within3[kAt1] / learned.n >= 0.985);
            // At 0.5 s the step is coming on: on some boots it has, on others
            // not yet. Near the next bin the sigma takes the chance that its
            // offset holds (Calibrator::shape_at), which the samples held of
            // this bin cannot tell, and serves the two offsets as their
            // mixture's 1 % beyond 2.58 sigmas: the step.5/.8's boots were
            // 0.644 within 3 sigma when it took the one bin's offset, 0.946
            // when the held samples narrowed that chance too, 0.969 with the
            // mixture's moments alone; the step.25/.5's 0.996.
            CHECK(learned.within3[kAt05] / learned.n > fixed.within3[kAt05] / fixed.n + 0.3);
            CHECK(learned.within3[kAt05] / learned.n >= 0.99);
            CHECK(learned.within1[kAt05] / learned.n >= 0.60);
            // Before this boot's first block the shape is taken too, from
            // the first still sample: at 0.4 s the step.25/.5's boots were
            // 0.471 within 3 sigma while the first block chose it.
            CHECK(learned.within3[kAt04] / learned.n >= 0.97);
            // The longest held step: 3 s after power-up its error falls by a
            // tenth and more, and at 10 s the sigma covers more of it.
            if (f.onset_s == 0.5) {
                CHECK(learned.ratio(kAt3) < 0.9 * fixed.ratio(kAt3));
                CHECK(learned.within1[kAt10] / learned.n > fixed.within1[kAt10] / fixed.n + 0.02);
                // Issue 27's targets at 10 s, but for boots whose step
                // outlasts the settle point (a 20 % spread in onset and
                // length): their settled mean carries the step too, and the
                // prior their history left agrees with it.
                CHECK(learned.within1[kAt10] / learned.n >= 0.60);
                CHECK(learned.within3[kAt10] / learned.n >= 0.985);
            }
        } else if (f.shape == TransientShape::Bump && f.onset_s < 0.5) {
            // A short, early bump: its boots' 0.25 s bins are too noisy to
            // tell it from the exponential on most boots (the shape is taken
            // on 37 %), but they often stand beyond it by a deviate of 1.5
            // to 2.5. There the sigma takes the shape possible at that share
            // (settling_shape_possible_sigmas): at 0.5 s, its height, 0.533
            // of the axes were within 3 sigma without it, 0.762 with it as
            // moments, 0.793 with it as a mixture (the shape's offset holds
            // on its share of boots, not on the others).
            CHECK(learned.within3[kAt05] / learned.n > fixed.within3[kAt05] / fixed.n + 0.3);
            CHECK(learned.within3[kAt05] / learned.n >= 0.78);
            // As it rises, before this boot's first block: 0.651 while the
            // first block chose the shape, 0.839 with the first still sample.
            CHECK(learned.within3[kAt04] / learned.n >= 0.80);
            // Once it is over, issue 27's targets, nearly.
            CHECK(learned.within1[kAt1] / learned.n >= 0.60);
            CHECK(learned.within3[kAt1] / learned.n >= 0.985);
            no_worse_after_1s(fixed, learned);
        } else if (f.shape == TransientShape::Bump) {
            // A bump whose onset and length wander by a fifth from boot to
            // boot: no one bin holds it at every boot, the run of bins it
            // wanders in does, and the shape is learned.
            CHECK(learned.shape_learned > 0.85);
            // At 1 s it is at its height on most boots: served, with a sigma
            // that covers it where the exponential's covered under a third.
            CHECK(learned.within3[kAt1] / learned.n > fixed.within3[kAt1] / fixed.n + 0.5);
            // The 8 % of boots that do not take the shape mostly stand
            // beyond the exponential by some deviate, and their sigma takes
            // it in part: 0.942 without that, 0.981 with it as moments,
            // 0.988 as a mixture, 0.990 with the shape's variance a
            // Student t's of the axes that taught it (0.550 to 0.583 within
            // 1 sigma by that).
            CHECK(learned.within3[kAt1] / learned.n >= 0.99);
            CHECK(learned.within1[kAt1] / learned.n >= 0.575);
            CHECK(learned.ratio(kAt1) < 0.85 * fixed.ratio(kAt1));
            // Before it, as it may be coming on: covered.
            CHECK(learned.within3[kAt04] / learned.n >= 0.99);
            CHECK(learned.within3[kAt05] / learned.n >= 0.99);
            // After it: no worse than the exponential.
            no_worse_after_1s(fixed, learned);
        } else {
            // A device that never shows one learns that, and loses nothing by it.
            CHECK(learned.probability_last < 0.5 * assumed);
            CHECK(learned.shape_learned < 0.05);
            for (int k = 0; k < kT; ++k) {
                INFO("at " << kTimes[k] << " s");
                // Issue 27's sigma targets, with a prior from the device's own boots.
                CHECK(learned.within1[k] / learned.n >= 0.60);
                // At 0.5 s a little wide (0.80 and 0.81; of 720 axes, a
                // standard error of 0.015): an offset in progress is still
                // believed of 1 boot in 100.
                CHECK(learned.within1[k] / learned.n <= (k <= kAt05 ? 0.83 : 0.80));
                CHECK(learned.within3[k] / learned.n >= 0.99);
                CHECK(learned.ratio(k) < 1.02 * fixed.ratio(k));
                // Before the settle point, the learned sigma is no wider (an
                // offset in progress is believed less), but for the boots
                // whose profiles happen to stand a deviate of 1.5 to 2.5
                // beyond the exponential (8 to 15 % of them) and take a shape
                // possible in part, as a mixture: at most 12 axes of 720 more
                // within 1 sigma (at 0.4 s; 3 with the shape's moments).
                // After it, the same.
                if (kTimes[k] < CalibratorOptions{}.transient_settle_s) {
                    CHECK(learned.within1[k] <= fixed.within1[k] + 0.02 * fixed.n);
                    continue;
                }
                CHECK(std::abs(learned.within1[k] - fixed.within1[k]) / fixed.n < 0.01);
                CHECK(learned.within3[k] / learned.n >= fixed.within3[k] / fixed.n - 0.002);
            }
        }
    }
}

TEST_CASE("with the spread's prior flat below the boots' noise, 3 sigma holds at 1, 3 and 10 s for every family",
          "[sim][transient][prior]") {
    using namespace learned_settling;
    // The devices above: a turn-on spread of 0.3 sigmas of a 1 s mean, about
    // the noise of each boot's own 10 s estimate. From six boots on, the
    // log-normal prior on the spread is overconfident there (0.95 within 3
    // sigma, tests/unit/test_prior.cpp), and the boots that follow are
    // served 0.988 and 0.989 within 3 sigma at 3 s (step.25/.5, bump.5/.8)
    // and 0.989 at 10 s (step.5/.8). Flat below the noise: 0.990 or more at
    // 1, 3 and 10 s, at about 0.04 more within 1 sigma in the first second.
    // (The longer step at 2 s, where it ends on some boots and not on
    // others, is 0.978, and 0.971 by default.)
    const auto& families = kFamilies;
    PriorOptions flat;
    flat.spread_flat_below_noise = true;
    const bool judged = test::judges_sweep();
    for (const Settling& f : families) {
        const Score s = run(f, true, kTimes, flat);
        print(f, true, s);
        if (!judged) continue;
        INFO(f.name);
        for (int k : {kAt1, kAt3, kAt10}) {
            INFO("at " << kTimes[k] << " s");
            CHECK(s.within3[k] / s.n >= 0.99);
            CHECK(s.within1[k] / s.n >= 0.56);
        }
        for (int k : {kAt3, kAt10}) {
            INFO("at " << kTimes[k] << " s");
            CHECK(s.within1[k] / s.n >= 0.60);
            CHECK(s.within1[k] / s.n <= 0.80);
        }
    }
    // The default's shortfall, on the same devices: the flag is what lifts them.
    if (!judged) return;
    const Settling& step = families[2];
    const Score as_default = run(step, true);
    print(step, true, as_default);
    CHECK(as_default.within3[kAt3] / as_default.n < 0.99);
}

TEST_CASE("a wandering bump's falling side: the bin before may still hold, served as their mixture",
          "[sim][transient]") {
    using namespace learned_settling;
    // The bump from 0.5 s for 0.8 s, both spread by a fifth per boot, is
    // over on most boots by 1.3 s and still high on some. Near a bin's
    // start the sigma takes the chance that the bin before's larger offset
    // still holds, as the two offsets' mixture's 1 % beyond 2.58 sigmas:
    // 0.961 and 0.954 within 3 sigma at 1.05 and 1.3 s with their moments
    // alone.
    const Settling f{"bump.5/.8", 3, TransientShape::Bump, 0.5, 0.8};
    constexpr double kFalling[] = {1.05, 1.3};
    const Score fixed = run(f, false, kFalling), learned = run(f, true, kFalling);
    print(f, false, fixed, kFalling);
    print(f, true, learned, kFalling);
    if (!test::judges_sweep()) return;
    CHECK(learned.within3[0] / learned.n >= 0.97);
    CHECK(learned.within3[1] / learned.n >= 0.96);
    for (int k = 0; k < 2; ++k) {
        INFO("at " << kFalling[k] << " s");
        CHECK(learned.within3[k] / learned.n > fixed.within3[k] / fixed.n + 0.05);
        CHECK(learned.ratio(k) < fixed.ratio(k));
    }
    CHECK(learned.within1[1] / learned.n >= 0.60);
    CHECK(learned.within1[1] / learned.n <= 0.80);
}

TEST_CASE("learned settling grid", "[.][learned-settling]") {
    using namespace learned_settling;
    const Settling families[] = {
        {"none", 0, TransientShape::Exponential, 0, 0.5},   {"exp", 3, TransientShape::Exponential, 0, 0.5},
        {"bump0/.2", 3, TransientShape::Bump, 0, 0.2},      {"step0/.2", 3, TransientShape::Step, 0, 0.2},
        {"bump.25/.5", 3, TransientShape::Bump, 0.25, 0.5}, {"bump.5/.8", 3, TransientShape::Bump, 0.5, 0.8},
        {"step.25/.5", 3, TransientShape::Step, 0.25, 0.5}, {"step.5/.8", 3, TransientShape::Step, 0.5, 0.8}};
    for (const Settling& f : families)
        for (bool learn : {false, true}) print(f, learn, run(f, learn));
}

namespace learned_settling {
// The best linear estimate of bias plus settling offset at one moment,
// given a covariance of the offsets' bin means, the prior the device's
// history gives and the bins' means so far, the noise known: Gaussian
// conditioning per axis. The offset served is its bin's mean, as the
// calibrator serves it.
struct Linear {
    double within1 = 0, within3 = 0, sq = 0, n = 0;
    void add(double err, double var) {
        within1 += std::abs(err) <= std::sqrt(var);
        within3 += std::abs(err) <= 3 * std::sqrt(var);
        sq += err * err;
        n += 1;
    }
};

constexpr int kBins = 6;  // of block_s, to the settle point
constexpr double kBinS = 0.25;

// x = [bias, offset in bins 0..5]; the bins seen are means of `count` samples.
void condition(const Eigen::MatrixXd& C, double prior_bias, double prior_var, const double (&bin_mean)[kBins],
               const int (&count)[kBins], double noise_var, int served_bin, double& mean, double& var) {
    Eigen::MatrixXd P = Eigen::MatrixXd::Zero(kBins + 1, kBins + 1);
    Eigen::VectorXd x = Eigen::VectorXd::Zero(kBins + 1);
    P(0, 0) = prior_var;
    x[0] = prior_bias;
    P.bottomRightCorner(kBins, kBins) = C;
    for (int k = 0; k < kBins; ++k) {
        if (count[k] == 0) continue;
        Eigen::VectorXd h = Eigen::VectorXd::Zero(kBins + 1);
        h[0] = h[k + 1] = 1;
        const Eigen::VectorXd Ph = P * h;
        const double S = h.dot(Ph) + noise_var / count[k];
        x += Ph * ((bin_mean[k] - h.dot(x)) / S);
        P -= Ph * Ph.transpose() / S;
    }
    Eigen::VectorXd g = Eigen::VectorXd::Zero(kBins + 1);
    g[0] = 1;
    if (served_bin < kBins) g[served_bin + 1] = 1;
    mean = g.dot(x);
    var = g.dot(P * g);
}
}  // namespace learned_settling

// Why the learned shape is one component and not the bins' whole
// covariance, and how much of issue 27's targets a linear estimate could
// meet 1 s after power-up for a bump whose onset and length wander by a
// fifth: told the true covariance of its bin means (from 300 more boots of
// each device), its own boots' prior and the noise, not the boot's timing.
TEST_CASE("a wandering bump: one component serves as well as the bins' whole covariance", "[sim][transient]") {
    using namespace learned_settling;
    const Settling f{"bump.5/.8", 3, TransientShape::Bump, 0.5, 0.8};
    const int devices = test::sweep_size(kDevices);
    const double noise_var = kArw * kArw * kRateHz, floor_var = 1e-4 * 1e-4;  // per sample; the sim's B
    const int n_served = int(std::lround(1.0 * kRateHz));                     // 1 s after power-up
    Linear full, one;
    for (int d = 0; d < devices; ++d) {
        // The true covariance of the offsets' bin means, pooled over the axes.
        Eigen::MatrixXd C = Eigen::MatrixXd::Zero(kBins, kBins);
        double draws = 0;
        for (int boot = 1000; boot < 1300; ++boot) {
            GyroSimulator sim(device(f, d, boot));
            Eigen::Matrix<double, kBins, 3> m = Eigen::Matrix<double, kBins, 3>::Zero();
            ImuSample x;
            SimTruth t;
            const int per_bin = int(std::lround(kBinS * kRateHz));
            for (int i = 0; i < kBins * per_bin; ++i) {
                sim.next(x, t);
                m.row(i / per_bin) += t.transient_rad_s.transpose() / per_bin;
            }
            C += m * m.transpose();
            draws += 3;
        }
        C /= draws;
        // One component: the leading one, and what it leaves of each bin's variance.
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(C);
        const Eigen::VectorXd u = eig.eigenvectors().col(kBins - 1);
        Eigen::MatrixXd C1 = eig.eigenvalues()[kBins - 1] * u * u.transpose();
        for (int k = 0; k < kBins; ++k) C1(k, k) = std::max(C1(k, k), C(k, k));
        // The device's boots as gyrod keeps them, for the prior.
        std::vector<BootRecord> history;
        for (int boot = 0; boot < kBoots; ++boot) {
            GyroSimulator sim(device(f, d, boot));
            const BiasPrior prior = prior_from_history(history, PriorOptions{});
            CalibratorOptions o;
            o.bias_instability_rad_s = sim.config().error.bias_instability_rad_s;
            Calibrator cal(o, kRateHz, prior);
            double sum[3][kBins] = {};
            int count[kBins] = {};
            Vec3 truth = Vec3::Zero();
            ImuSample x;
            SimTruth t;
            for (int i = 1; i <= int(kBootS * kRateHz); ++i) {
                sim.next(x, t);
                cal.update(x);
                if (i > n_served) continue;
                const int k = std::min(kBins - 1, int(double(i - 1) / kRateHz / kBinS));
                for (int a = 0; a < 3; ++a) sum[a][k] += x.gyro_rad_s[a];
                ++count[k];
                if (i == n_served) truth = t.bias_rad_s;
            }
            history.push_back(boot_record(cal.estimate(), kBootS));
            if (boot < kFirstScored || !prior.valid) continue;
            const int served_bin = std::min(kBins, int(double(n_served - 1) / kRateHz / kBinS));
            for (int a = 0; a < 3; ++a) {
                double bin_mean[kBins] = {};
                for (int k = 0; k < kBins; ++k) bin_mean[k] = count[k] ? sum[a][k] / count[k] : 0.0;
                const double prior_var = prior.sigma_rad_s[a] * prior.sigma_rad_s[a] + floor_var;
                double m, v;
                condition(C, prior.bias_rad_s[a], prior_var, bin_mean, count, noise_var, served_bin, m, v);
                full.add(m - truth[a], v + floor_var);
                condition(C1, prior.bias_rad_s[a], prior_var, bin_mean, count, noise_var, served_bin, m, v);
                one.add(m - truth[a], v + floor_var);
            }
        }
    }
    std::printf(
        "wandering bump at 1 s, the true covariance: whole %.3f/%.3f RMS %.3g, one component %.3f/%.3f RMS %.3g\n",
        full.within1 / full.n, full.within3 / full.n, std::sqrt(full.sq / full.n), one.within1 / one.n,
        one.within3 / one.n, std::sqrt(one.sq / one.n));
    if (!test::judges_sweep()) return;
    // One component loses nothing that matters against the whole covariance.
    CHECK(one.within1 / one.n >= full.within1 / full.n - 0.02);
    CHECK(one.within3 / one.n >= full.within3 / full.n - 0.005);
    CHECK(std::sqrt(one.sq / one.n) <= 1.02 * std::sqrt(full.sq / full.n));
    // Told the true covariance, the targets are within reach at 1 s: what
    // the calibrator misses of them there is what its 6 to 11 boots of
    // noisy profiles do not tell of that covariance.
    CHECK(full.within3 / full.n >= 0.99);
    CHECK(full.within1 / full.n >= 0.58);
}

// The shape test looks at every run of bins, so its chances multiply: on a
// device that settles as modelled, from its second boot (three axes of one
// earlier profile) to its twelfth, few boots may take a shape from noise.
TEST_CASE("a device that settles as modelled seldom takes a shape from noise, at any boot", "[sim][transient]") {
    using namespace learned_settling;
    const Settling families[] = {{"none", 0, TransientShape::Exponential, 0, 0.5},
                                 {"exp", 3, TransientShape::Exponential, 0, 0.5}};
    const int devices = test::sweep_size(200);
    for (const Settling& f : families) {
        int learned[kBoots] = {};
        for (int d = 0; d < devices; ++d) {
            std::vector<BootRecord> history;
            for (int boot = 0; boot < kBoots; ++boot) {
                GyroSimulator sim(device(f, 2000 + d, boot));  // devices of their own, not the grid's
                CalibratorOptions o;
                o.bias_instability_rad_s = sim.config().error.bias_instability_rad_s;
                Calibrator cal(o, kRateHz, prior_from_history(history, PriorOptions{}));
                ImuSample x;
                SimTruth t;
                for (int i = 0; i < int(kBootS * kRateHz); ++i) {
                    sim.next(x, t);
                    cal.update(x);
                }
                learned[boot] += cal.settling_shape_learned() ? 1 : 0;
                history.push_back(boot_record(cal.estimate(), kBootS));
            }
        }
        std::printf("%-4s share of %d devices taking a learned shape, boots 1-%d:", f.name, devices, kBoots);
        double total = 0;
        for (int boot = 0; boot < kBoots; ++boot) {
            std::printf(" %.3f", double(learned[boot]) / devices);
            total += double(learned[boot]) / devices / (kBoots - 1);
        }
        std::printf("\n");
        if (!test::judges_sweep()) continue;
        INFO(f.name);
        CHECK(learned[0] == 0);  // no profiles yet
        for (int boot = 1; boot < kBoots; ++boot) {
            INFO("boot " << boot + 1);
            CHECK(double(learned[boot]) / devices <= 0.03);
        }
        CHECK(total <= 0.015);
    }
}
