// The sigma served stays honest over minutes of refining: the flicker floor
// keeps it from claiming less than the bias wanders.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>

#include "model/calibrator.h"
#include "model/gyro_sim.h"
#include "support/test_support.h"

using namespace gyrod;

TEST_CASE("over five minutes of refining the sigma served keeps covering the flicker", "[sim][sigma]") {
    const double ts[] = {10, 30, 60, 120, 300};
    const bool judged = test::judges_sweep();
    const int boots = test::sweep_size(40);
    for (bool floor : {true, false}) {
        double within1[5] = {}, within3[5] = {};
        int n = 0;
        for (int boot = 0; boot < boots; ++boot) {
            SimConfig c;
            c.seed = 77;
            c.boot = uint32_t(boot);
            c.rate_hz = 100;
            c.error.arw_rad_s_sqrt_hz = 1e-3;
            c.error.bias_instability_rad_s = 5e-5;
            c.error.rrw_rad_s_sqrt_s = 0;
            GyroSimulator sim(c);
            CalibratorOptions o;
            o.bias_instability_rad_s = floor ? 5e-5 : 0;  // as gyrod passes what sim: knows
            o.assumed_bias_instability_rad_s = floor ? o.assumed_bias_instability_rad_s : 1e-12;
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
