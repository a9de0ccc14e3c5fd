// The first boots of a device: the prior on its turn-on spread learns from
// every boot, so the second and third boots are served about as well as by an
// oracle that knows the spread, and a device far wider than assumed is served
// no worse than by the fixed default the prior used to take until three boots.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <functional>

#include "model/calibrator.h"
#include "model/gyro_sim.h"
#include "model/prior.h"
#include "support/test_support.h"

using namespace gyrod;

namespace first_boots {

using PriorRule = std::function<BiasPrior(const std::vector<BootRecord>&)>;

struct Family {
    const char* name;
    double repeatability_rad_s;  // sim: the device's true turn-on spread
    double scale_rad_s;          // what the prior assumes (--repeatability)
};

constexpr double kArw = 1e-3;  // sigma of a 1 s mean (rad/s)
constexpr int kDevices = 240;
constexpr int kBoots = 3;
constexpr double kBootS = 10.0;  // still time of each boot, whose end is stored (s)
constexpr double kScoreS = 1.0;  // the bias served this long after power-up is scored (s)

SimConfig device(const Family& f, int d, int boot) {
    SimConfig c;
    c.seed = 9000 + uint64_t(d);
    c.boot = uint32_t(boot);
    c.rate_hz = 200;
    c.error.arw_rad_s_sqrt_hz = kArw;
    c.error.turn_on_repeatability_rad_s = f.repeatability_rad_s;
    c.error.rrw_rad_s_sqrt_s = 0;
    return c;
}

double median_of(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t m = v.size() / 2;
    return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

// A prior with this center rule and a sigma a function of n and the records.
BiasPrior centred_prior(const std::vector<BootRecord>& h, const std::function<double(int axis)>& sigma) {
    BiasPrior p;
    if (h.empty()) return p;
    p.valid = true;
    for (int a = 0; a < 3; ++a) {
        std::vector<double> b;
        for (const auto& r : h) b.push_back(r.bias_rad_s[a]);
        p.bias_rad_s[a] = median_of(b);
        p.sigma_rad_s[a] = sigma(a);
    }
    return p;
}

struct Score {
    double rms[kBoots] = {};          // per boot index (boots 1 and 2 are scored)
    double prior_sigma[kBoots] = {};  // mean sigma of the prior served at power-up
};

// Runs every device's boots once; each rule's prior is scored on the same samples.
std::vector<Score> run(const Family& f, const std::vector<PriorRule>& rules) {
    std::vector<Score> scores(rules.size());
    PriorOptions po;
    po.default_repeatability_rad_s = f.scale_rad_s;
    std::vector<double> n_axes(kBoots, 0);
    const int devices = test::sweep_size(kDevices);
    for (int d = 0; d < devices; ++d) {
        std::vector<BootRecord> history;
        for (int boot = 0; boot < kBoots; ++boot) {
            GyroSimulator sim(device(f, d, boot));
            std::vector<ImuSample> samples(size_t(kBootS * sim.config().rate_hz));
            Vec3 truth_at_score = Vec3::Zero();
            SimTruth t;
            for (size_t i = 0; i < samples.size(); ++i) {
                sim.next(samples[i], t);
                if (i + 1 == size_t(kScoreS * sim.config().rate_hz)) truth_at_score = t.bias_rad_s;
            }
            if (boot > 0)
                for (size_t r = 0; r < rules.size(); ++r) {
                    const BiasPrior p = rules[r](history);
                    Calibrator cal(CalibratorOptions{}, sim.config().rate_hz, p);
                    for (size_t i = 0; i < size_t(kScoreS * sim.config().rate_hz); ++i) cal.update(samples[i]);
                    for (int a = 0; a < 3; ++a) {
                        const double e = cal.estimate().bias_rad_s[a] - truth_at_score[a];
                        scores[r].rms[boot] += e * e;
                        scores[r].prior_sigma[boot] += p.sigma_rad_s[a];
                    }
                }
            n_axes[size_t(boot)] += 3;
            // What gyrod stores at the end of the boot, with the learning prior.
            Calibrator cal(CalibratorOptions{}, sim.config().rate_hz, prior_from_history(history, po));
            for (const auto& s : samples) cal.update(s);
            history.push_back(boot_record(cal.estimate(), kBootS));
        }
    }
    for (auto& s : scores)
        for (int b = 1; b < kBoots; ++b) {
            s.rms[b] = std::sqrt(s.rms[b] / n_axes[size_t(b)]);
            s.prior_sigma[b] /= n_axes[size_t(b)];
        }
    return scores;
}

double median_record_var(const std::vector<BootRecord>& h, int a) {
    std::vector<double> v;
    for (const auto& r : h) v.push_back(r.sigma_rad_s[a] * r.sigma_rad_s[a]);
    return median_of(v);
}

PriorRule learning(double scale) {
    return [scale](const std::vector<BootRecord>& h) {
        PriorOptions po;
        po.default_repeatability_rad_s = scale;
        return prior_from_history(h, po);
    };
}

// Knows the device's true spread: the center's own error and the next draw.
PriorRule oracle(double repeatability) {
    return [repeatability](const std::vector<BootRecord>& h) {
        const double r2 = repeatability * repeatability;
        return centred_prior(h,
                             [&](int a) { return std::sqrt(r2 + (r2 + median_record_var(h, a)) / double(h.size())); });
    };
}

// The rule before: the assumed spread, fixed until three boots are known.
PriorRule fixed_default(double scale) {
    return [scale](const std::vector<BootRecord>& h) {
        return centred_prior(h, [&](int) { return scale * std::sqrt(1.0 + 1.0 / double(h.size())); });
    };
}

void print(const Family& f, const char* rule, const Score& s) {
    std::printf("%-34s %-14s boot 2: rms %.4f mrad/s (prior sigma %.4f)  boot 3: rms %.4f (prior sigma %.4f)\n", f.name,
                rule, s.rms[1] * 1e3, s.prior_sigma[1] * 1e3, s.rms[2] * 1e3, s.prior_sigma[2] * 1e3);
}

TEST_CASE("first boots: with the spread known as --repeatability, boots 2 and 3 within 1.3x an oracle at 1 s",
          "[sim][prior][first-boots]") {
    for (const Family f : {Family{"spread 0.3x a 1 s mean's sigma", 0.3 * kArw, 0.3 * kArw},
                           Family{"spread 3x a 1 s mean's sigma", 3 * kArw, 3 * kArw}}) {
        const auto s = run(f, {learning(f.scale_rad_s), oracle(f.repeatability_rad_s)});
        print(f, "learning", s[0]);
        print(f, "oracle", s[1]);
        if (!test::judges_sweep()) continue;
        INFO(f.name);
        CHECK(s[0].rms[1] <= 1.3 * s[1].rms[1]);
        CHECK(s[0].rms[2] <= 1.3 * s[1].rms[2]);
    }
}

TEST_CASE("first boots: a device 10x wider than assumed is served no worse than by the fixed default",
          "[sim][prior][first-boots]") {
    const Family f{"spread 10x the assumed scale", 3 * kArw, 0.3 * kArw};
    const auto s = run(f, {learning(f.scale_rad_s), fixed_default(f.scale_rad_s)});
    print(f, "learning", s[0]);
    print(f, "fixed default", s[1]);
    if (!test::judges_sweep()) return;
    CHECK(s[0].rms[1] <= s[1].rms[1]);
    CHECK(s[0].rms[2] <= s[1].rms[2]);
}

TEST_CASE("first boots: two boots that agree count, where the assumed scale is 100x too wide",
          "[sim][prior][first-boots]") {
    // As the report's MEMS gyro: a spread far below the 5 mrad/s default and below a 1 s mean's sigma.
    const Family f{"spread 0.05x, scale 100x it", 0.05 * kArw, 5 * kArw};
    const auto s = run(f, {learning(f.scale_rad_s), fixed_default(f.scale_rad_s), oracle(f.repeatability_rad_s)});
    print(f, "learning", s[0]);
    print(f, "fixed default", s[1]);
    print(f, "oracle", s[2]);
    if (!test::judges_sweep()) return;
    CHECK(s[0].prior_sigma[2] < 0.2 * s[1].prior_sigma[2]);  // the third boot's prior is believed
    CHECK(s[0].rms[2] < 0.8 * s[1].rms[2]);
    CHECK(s[0].rms[1] <= 1.001 * s[1].rms[1]);  // one boot says nothing of the spread: as before
}

// The sigma served on boots 2 to 10 of a device, each with the prior its
// earlier boots leave (their end stored, as gyrod does), at 0.5 to 30 s after
// power-up. A prior from a few boots is a mixture over the spreads they
// leave possible, with tails one normal lacks: served as one normal (and the
// scatter of three boots a MAD), boots 4 to 6 had 87 to 94 % within 3 sigma
// at 1 and 3 s; with the prior's tail (PriorOptions::tail_probability) every
// cell has 96 % or more, and all of them together 98.9 %; with the mixture's
// sigma widened to its 99 % point (model/calibrator.cpp, tail_sigma) 97.7 %
// and 99.5 %.
TEST_CASE("first boots: the sigma served on boots 2 to 10 covers from 0.5 s after power-up",
          "[sim][prior][first-boots][sigma]") {
    constexpr double kTimes[] = {0.5, 1, 3, 10, 30};
    constexpr int kT = 5, kBootsPerDevice = 10;
    double within1[kBootsPerDevice][kT] = {}, within3[kBootsPerDevice][kT] = {};
    int axes[kBootsPerDevice] = {};
    const int devices = test::sweep_size(100);
    for (int d = 0; d < devices; ++d) {
        std::vector<BootRecord> history;
        for (int boot = 0; boot < kBootsPerDevice; ++boot) {
            SimConfig c;
            c.seed = 7000 + uint64_t(d);
            c.boot = uint32_t(boot);
            c.rate_hz = 100;
            c.error.arw_rad_s_sqrt_hz = kArw;
            c.error.turn_on_repeatability_rad_s = kArw;  // a spread of a 1 s mean's sigma
            GyroSimulator sim(c);
            CalibratorOptions o;
            o.bias_instability_rad_s = c.error.bias_instability_rad_s;  // as gyrod passes what sim: knows
            o.rrw_rad_s_sqrt_s = c.error.rrw_rad_s_sqrt_s;
            Calibrator cal(o, c.rate_hz, prior_from_history(history, PriorOptions{}));
            ImuSample s;
            SimTruth t;
            for (int i = 1, k = 0; k < kT; ++i) {
                sim.next(s, t);
                cal.update(s);
                if (double(i) / c.rate_hz + 1e-9 < kTimes[k]) continue;
                const BiasEstimate& e = cal.estimate();
                for (int a = 0; a < 3; ++a) {
                    const double err = std::abs(e.bias_rad_s[a] - t.bias_rad_s[a]);
                    within1[boot][k] += err <= e.sigma_rad_s[a] ? 1 : 0;
                    within3[boot][k] += err <= 3 * e.sigma_rad_s[a] ? 1 : 0;
                }
                ++k;
            }
            axes[boot] += 3;
            history.push_back(boot_record(cal.estimate(), 30));
        }
    }
    std::printf("share within 1 / 3 sigma at T after power-up, the prior from the boots before\n");
    double pooled1 = 0, pooled3 = 0;
    int cells = 0;
    for (int boot = 1; boot < kBootsPerDevice; ++boot) {
        std::printf("boot %2d:", boot + 1);
        for (int k = 0; k < kT; ++k) {
            within1[boot][k] /= axes[boot];
            within3[boot][k] /= axes[boot];
            std::printf("  %4.1f s %.2f/%.3f", kTimes[k], within1[boot][k], within3[boot][k]);
            pooled1 += within1[boot][k];
            pooled3 += within3[boot][k];
            ++cells;
        }
        std::printf("\n");
    }
    pooled1 /= cells;
    pooled3 /= cells;
    std::printf("pooled over boots 2-10 and T: %.3f within 1 sigma, %.3f within 3\n", pooled1, pooled3);
    if (!test::judges_sweep()) return;
    for (int boot = 1; boot < kBootsPerDevice; ++boot)
        for (int k = 0; k < kT; ++k) {
            INFO("boot " << boot + 1 << " at " << kTimes[k] << " s");
            CHECK(within1[boot][k] >= 0.60);
            // 300 axes per cell, a standard error of 0.023: the widest is
            // boot 3 at 0.5 s, 0.827 (0.820 with a shape possible served as
            // its moments, not as its mixture).
            CHECK(within1[boot][k] <= 0.83);
            CHECK(within3[boot][k] >= 0.97);
        }
    CHECK(pooled1 >= 0.65);
    CHECK(pooled1 <= 0.75);
    CHECK(pooled3 >= 0.992);
}

}  // namespace first_boots
