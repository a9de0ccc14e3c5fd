// The sigma served stays honest over minutes of refining: the flicker floor
// keeps it from claiming less than the bias wanders.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <random>
#include <utility>

#include "model/calibrator.h"
#include "model/gyro_sim.h"
#include "support/test_support.h"

using namespace gyrod;

namespace {
// A 100 Hz device of white noise N and flicker B alone (rad/s/sqrt(Hz), rad/s).
SimConfig flicker_device(uint64_t seed, int boot, double n, double b, double k = 0) {
    SimConfig c;
    c.seed = seed;
    c.boot = uint32_t(boot);
    c.rate_hz = 100;
    c.error.arw_rad_s_sqrt_hz = n;
    c.error.bias_instability_rad_s = b;
    c.error.rrw_rad_s_sqrt_s = k;
    return c;
}

constexpr double kBootTimes[] = {10, 30, 60, 120, 300};  // when four_boots scores (s)

struct FourBoots {
    double within1[2][5] = {}, within3[2][5] = {};            // [first, fourth boot][time]: share of axis errors
    double axis_within1[3][5] = {}, axis_within3[3][5] = {};  // the fourth boot's, per axis
    int b_learned = 0, k_learned = 0;                         // devices that had learned B, K by the fourth boot
};

// Four boots of five still minutes of an Xsens-like device (N 1.3e-4, B
// 6.7e-5, K k), devices of seeds seed_base + d, each boot's Calibrator
// starting from the Allan sums the boots before left (as the state file
// carries them); the first and the fourth scored at kBootTimes. axis_k adds
// a walk of that K per axis (rad/s/sqrt(s)) to the simulator's, from its own
// fixed-seed stream.
FourBoots four_boots(uint64_t seed_base, int devices, double k, const CalibratorOptions& o,
                     const Vec3& axis_k = Vec3::Zero()) {
    FourBoots out;
    for (int d = 0; d < devices; ++d) {
        AllanSums carried;
        std::mt19937_64 walk_rng(seed_base * 7919 + uint64_t(d));
        std::normal_distribution<double> normal;
        for (int boot = 0; boot < 4; ++boot) {
            const SimConfig c = flicker_device(seed_base + uint64_t(d), boot, 1.3e-4, 6.7e-5, k);
            GyroSimulator sim(c);
            Vec3 walk = Vec3::Zero();
            const double sqrt_dt = std::sqrt(1.0 / c.rate_hz);
            BiasPrior prior;
            prior.allan = carried;
            Calibrator cal(o, c.rate_hz, prior);
            ImuSample s;
            SimTruth t;
            const int scored = boot == 0 ? 0 : boot == 3 ? 1 : -1;
            for (int i = 0, j = 0; j < 5; ++i) {
                sim.next(s, t);
                for (int a = 0; a < 3; ++a)
                    if (axis_k[a] > 0) walk[a] += axis_k[a] * sqrt_dt * normal(walk_rng);
                s.gyro_rad_s += walk;
                t.bias_rad_s += walk;
                cal.update(s);
                if (double(i) / c.rate_hz < kBootTimes[j]) continue;
                const BiasEstimate& e = cal.estimate();
                for (int a = 0; a < 3 && scored >= 0; ++a) {
                    const double err = std::abs(e.bias_rad_s[a] - t.bias_rad_s[a]);
                    out.within1[scored][j] += err <= e.sigma_rad_s[a] ? 1.0 / (3 * devices) : 0;
                    out.within3[scored][j] += err <= 3 * e.sigma_rad_s[a] ? 1.0 / (3 * devices) : 0;
                    if (scored == 1) {
                        out.axis_within1[a][j] += err <= e.sigma_rad_s[a] ? 1.0 / devices : 0;
                        out.axis_within3[a][j] += err <= 3 * e.sigma_rad_s[a] ? 1.0 / devices : 0;
                    }
                }
                ++j;
            }
            if (boot == 3) {
                out.b_learned += cal.bias_instability_learned() ? 1 : 0;
                out.k_learned += cal.rrw_learned() ? 1 : 0;
            }
            carried = cal.allan_sums();
        }
    }
    return out;
}
}  // namespace

TEST_CASE("over five minutes of refining the sigma served keeps covering the flicker", "[sim][sigma]") {
    const double ts[] = {10, 30, 60, 120, 300};
    const bool judged = test::judges_sweep();
    const int boots = test::sweep_size(40);
    // floor: B known, as gyrod passes what sim: knows, or not at all; told:
    // the white noise too, exact, where the detector's learned one reads a
    // little high.
    for (auto [floor, told] : {std::pair{true, false}, std::pair{true, true}, std::pair{false, false}}) {
        double within1[5] = {}, within3[5] = {};
        int n = 0;
        for (int boot = 0; boot < boots; ++boot) {
            const SimConfig c = flicker_device(77, boot, 1e-3, 5e-5);
            GyroSimulator sim(c);
            CalibratorOptions o;
            if (told) o.stationarity.gyro_noise_rad_s = c.error.arw_rad_s_sqrt_hz * std::sqrt(c.rate_hz);
            o.bias_instability_rad_s = floor ? 5e-5 : 0;  // as gyrod passes what sim: knows
            o.assumed_bias_instability_rad_s = floor ? o.assumed_bias_instability_rad_s : 1e-12;
            o.learn_bias_instability = floor;  // no floor at all (this white noise hides B for an hour anyway)
            Calibrator cal(o, c.rate_hz);
            ImuSample s;
            SimTruth t;
            for (int i = 0, k = 0; k < 5; ++i) {
                sim.next(s, t);
                cal.update(s);
                if (double(i) / c.rate_hz < ts[k]) continue;
                const BiasEstimate& e = cal.estimate();
                for (int a = 0; a < 3; ++a) {
                    const double err = std::abs(e.bias_rad_s[a] - t.bias_rad_s[a]);
                    within1[k] += err <= e.sigma_rad_s[a] ? 1 : 0;
                    within3[k] += err <= 3 * e.sigma_rad_s[a] ? 1 : 0;
                }
                ++k;
            }
            n += 3;
        }
        std::printf("B 5e-5 %s%s:", floor ? "known, floored" : "unknown, no floor", told ? ", noise told" : "");
        for (int k = 0; k < 5; ++k) std::printf("  %3.0f s: %.2f / %.2f", ts[k], within1[k] / n, within3[k] / n);
        std::printf("  (within 1 / 3 sigma)\n");
        if (floor && judged)
            for (int k = 0; k < 5; ++k) {
                INFO((told ? "noise told, " : "") << "at " << ts[k] << " s");
                CHECK(within1[k] / n >= 0.58);
                CHECK(within1[k] / n <= 0.85);
                CHECK(within3[k] / n >= 0.97);
            }
    }
}

TEST_CASE("a bias instability learned from the device's own still data keeps the sigma honest", "[sim][sigma]") {
    // A device like the Xsens DOT (N 1.3e-4 rad/s/sqrt(Hz), B 6.7e-5 rad/s),
    // B not told: the assumed 3e-5 is too small from about 10 s on. Scored on
    // the first and the fourth of four boots.
    const bool judged = test::judges_sweep();
    const int devices = test::sweep_size(40);
    for (bool learn : {false, true}) {
        CalibratorOptions o;
        o.learn_bias_instability = learn;
        const FourBoots r = four_boots(4500, devices, 0, o);
        for (int b = 0; b < 2; ++b) {
            std::printf("B 6.7e-5 not told, %s, boot %d:", learn ? "learned" : "assumed 3e-5", b == 0 ? 1 : 4);
            for (int k = 0; k < 5; ++k)
                std::printf("  %3.0f s: %.2f / %.2f", kBootTimes[k], r.within1[b][k], r.within3[b][k]);
            std::printf("  (within 1 / 3 sigma)\n");
        }
        if (learn) std::printf("B learned by boot 4 on %d of %d devices\n", r.b_learned, devices);
        if (!judged) continue;
        for (int k = 2; k < 5; ++k) {
            INFO((learn ? "learned" : "assumed") << ", boot 4, at " << kBootTimes[k] << " s");
            if (learn) {
                CHECK(r.within1[1][k] >= 0.58);
                CHECK(r.within3[1][k] >= 0.97);
            } else {
                CHECK(r.within1[1][k] < 0.58);  // the case is one where the assumed B is too small
            }
        }
        if (learn) CHECK(r.b_learned == devices);
    }
}

TEST_CASE("a rate random walk learned from the device's own still data keeps the sigma honest", "[sim][sigma]") {
    // An Xsens-like device whose bias also walks, K 6e-5 rad/s/sqrt(s) (one
    // axis of x_stat_6 has 6.2e-5), neither B nor K told: with K left at 0 a
    // minute of walk leaves the sigma behind. Scored on the fourth boot.
    const bool judged = test::judges_sweep();
    const int devices = test::sweep_size(40);
    for (bool learn : {false, true}) {
        CalibratorOptions o;
        o.learn_rate_random_walk = learn;
        const FourBoots r = four_boots(4600, devices, 6e-5, o);
        std::printf("K 6e-5 not told, %s, boot 4:", learn ? "learned" : "left at 0");
        for (int k = 0; k < 5; ++k)
            std::printf("  %3.0f s: %.2f / %.2f", kBootTimes[k], r.within1[1][k], r.within3[1][k]);
        std::printf("  (within 1 / 3 sigma); K learned on %d of %d devices\n", r.k_learned, devices);
        if (!judged) continue;
        for (int k = 1; k < 5; ++k) {
            INFO((learn ? "learned" : "left at 0") << ", boot 4, at " << kBootTimes[k] << " s");
            if (learn) {  // measured 0.70-0.81 and 0.99-1.00 from 30 s on
                CHECK(r.within1[1][k] >= 0.6);
                CHECK(r.within1[1][k] <= 0.9);
                CHECK(r.within3[1][k] >= 0.96);
            } else {
                CHECK(r.within1[1][k] < 0.5);  // the case is one where K matters: 0.24-0.46
            }
        }
        if (learn) CHECK(r.k_learned >= devices * 9 / 10);  // 40 of 40
    }
}

TEST_CASE("an axis whose bias walks alone has its own K: the other axes keep their sigma", "[sim][sigma]") {
    // As x_stat_6: its x axis walks at K 6.2e-5 rad/s/sqrt(s), the others at
    // 7e-6 to 9e-6. A K pooled over the axes is too small for x and several
    // times too large for y and z. Scored per axis on the fourth boot.
    const bool judged = test::judges_sweep();
    const int devices = test::sweep_size(100);
    FourBoots by[2];
    for (bool per_axis : {false, true}) {
        CalibratorOptions o;
        o.learn_rrw_per_axis = per_axis;
        const FourBoots& r = by[per_axis] = four_boots(4700, devices, 7e-6, o, Vec3(6e-5, 0, 0));
        for (int a = 0; a < 3; ++a) {
            std::printf("K 6e-5 on x alone, %s, boot 4, axis %c:", per_axis ? "per axis" : "pooled", "xyz"[a]);
            for (int k = 0; k < 5; ++k)
                std::printf("  %3.0f s: %.2f / %.2f", kBootTimes[k], r.axis_within1[a][k], r.axis_within3[a][k]);
            std::printf("  (within 1 / 3 sigma)\n");
        }
    }
    if (!judged) return;
    // Per axis and time, 100 devices leave about 0.05 of sampling noise: the
    // 1-sigma gate is on each axis's mean over 30 to 300 s.
    double mean1[2][3] = {};
    for (int p = 0; p < 2; ++p)
        for (int a = 0; a < 3; ++a)
            for (int k = 1; k < 5; ++k) mean1[p][a] += by[p].axis_within1[a][k] / 4;
    for (int a = 0; a < 3; ++a) {
        INFO("per axis, axis "
             << "xyz"[a] << ": within 1 sigma over 30-300 s " << mean1[1][a]);
        CHECK(mean1[1][a] >= 0.6);
        CHECK(mean1[1][a] <= 0.8);
        for (int k = 1; k < 5; ++k) CHECK(by[1].axis_within3[a][k] >= 0.98);
    }
    // Pooled, y's sigma was too wide (0.86 within 1 sigma), x's too narrow at 30 s (0.51).
    CHECK(mean1[0][1] > 0.8);
    CHECK(by[0].axis_within1[0][1] < 0.58);
}
