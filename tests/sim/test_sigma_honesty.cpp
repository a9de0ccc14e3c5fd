// The sigma served stays honest over minutes of refining: the flicker floor
// keeps it from claiming less than the bias wanders.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>

#include "model/calibrator.h"
#include "model/gyro_sim.h"
#include "support/test_support.h"

using namespace gyrod;

namespace {
// A 100 Hz device of white noise N and flicker B alone (rad/s/sqrt(Hz), rad/s).
SimConfig flicker_device(uint64_t seed, int boot, double n, double b) {
    SimConfig c;
    c.seed = seed;
    c.boot = uint32_t(boot);
    c.rate_hz = 100;
    c.error.arw_rad_s_sqrt_hz = n;
    c.error.bias_instability_rad_s = b;
    c.error.rrw_rad_s_sqrt_s = 0;
    return c;
}
}  // namespace

TEST_CASE("over five minutes of refining the sigma served keeps covering the flicker", "[sim][sigma]") {
    const double ts[] = {10, 30, 60, 120, 300};
    const bool judged = test::judges_sweep();
    const int boots = test::sweep_size(40);
    for (bool floor : {true, false}) {
        double within1[5] = {}, within3[5] = {};
        int n = 0;
        for (int boot = 0; boot < boots; ++boot) {
            const SimConfig c = flicker_device(77, boot, 1e-3, 5e-5);
            GyroSimulator sim(c);
            CalibratorOptions o;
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
        std::printf("B 5e-5 %s:", floor ? "known, floored" : "unknown, no floor");
        for (int k = 0; k < 5; ++k) std::printf("  %3.0f s: %.2f / %.2f", ts[k], within1[k] / n, within3[k] / n);
        std::printf("  (within 1 / 3 sigma)\n");
        if (floor && judged)
            for (int k = 0; k < 5; ++k) {
                INFO("at " << ts[k] << " s");
                CHECK(within1[k] / n >= 0.58);
                CHECK(within3[k] / n >= 0.97);
            }
    }
}

TEST_CASE("a bias instability learned from the device's own still data keeps the sigma honest", "[sim][sigma]") {
    // A device like the Xsens DOT (N 1.3e-4 rad/s/sqrt(Hz), B 6.7e-5 rad/s),
    // B not told: the assumed 3e-5 is too small from about 10 s on. Four boots
    // of five still minutes, each starting from the Allan sums the ones before
    // left (as the state file carries them), scored on the first and the last.
    const double ts[] = {10, 30, 60, 120, 300};
    const bool judged = test::judges_sweep();
    const int devices = test::sweep_size(40);
    for (bool learn : {false, true}) {
        double within1[2][5] = {}, within3[2][5] = {};
        int learned_at_last = 0;
        for (int d = 0; d < devices; ++d) {
            AllanSums carried;
            for (int boot = 0; boot < 4; ++boot) {
                const SimConfig c = flicker_device(4500 + uint64_t(d), boot, 1.3e-4, 6.7e-5);
                GyroSimulator sim(c);
                CalibratorOptions o;
                o.learn_bias_instability = learn;
                BiasPrior prior;
                prior.allan = carried;
                Calibrator cal(o, c.rate_hz, prior);
                ImuSample s;
                SimTruth t;
                const int scored = boot == 0 ? 0 : boot == 3 ? 1 : -1;
                for (int i = 0, k = 0; k < 5; ++i) {
                    sim.next(s, t);
                    cal.update(s);
                    if (double(i) / c.rate_hz < ts[k]) continue;
                    const BiasEstimate& e = cal.estimate();
                    for (int a = 0; a < 3 && scored >= 0; ++a) {
                        const double err = std::abs(e.bias_rad_s[a] - t.bias_rad_s[a]);
                        within1[scored][k] += err <= e.sigma_rad_s[a] ? 1 : 0;
                        within3[scored][k] += err <= 3 * e.sigma_rad_s[a] ? 1 : 0;
                    }
                    ++k;
                }
                if (boot == 3) learned_at_last += cal.bias_instability_learned() ? 1 : 0;
                carried = cal.allan_sums();
            }
        }
        const double n = 3.0 * devices;
        for (int b = 0; b < 2; ++b) {
            std::printf("B 6.7e-5 not told, %s, boot %d:", learn ? "learned" : "assumed 3e-5", b == 0 ? 1 : 4);
            for (int k = 0; k < 5; ++k)
                std::printf("  %3.0f s: %.2f / %.2f", ts[k], within1[b][k] / n, within3[b][k] / n);
            std::printf("  (within 1 / 3 sigma)\n");
        }
        if (learn) std::printf("B learned by boot 4 on %d of %d devices\n", learned_at_last, devices);
        if (!judged) continue;
        for (int k = 2; k < 5; ++k) {
            INFO((learn ? "learned" : "assumed") << ", boot 4, at " << ts[k] << " s");
            if (learn) {
                CHECK(within1[1][k] / n >= 0.58);
                CHECK(within3[1][k] / n >= 0.97);
            } else {
                CHECK(within1[1][k] / n < 0.58);  // the case is one where the assumed B is too small
            }
        }
        if (learn) CHECK(learned_at_last == devices);
    }
}
