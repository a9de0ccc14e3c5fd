// The stationarity detector's inputs beside the gyro: temperature and the external hint.
#include <catch2/catch.hpp>
#include <cmath>

#include "model/base/rng.h"
#include "model/stationarity.h"

using namespace gyrod;

TEST_CASE("a fast temperature change is not still, a steady one is", "[detector][temperature]") {
    for (double rate_c_per_s : {0.0, 1.0}) {
        StationarityDetector det(StationarityOptions{}, 200.0);
        Rng rng(53);
        int still = 0;
        for (int i = 0; i < 2000; ++i) {
            ImuSample s;
            s.t_ns = int64_t(i) * 5000000;
            s.gyro_rad_s = Vec3(0.01 + rng.normal(0, 0.01), rng.normal(0, 0.01), rng.normal(0, 0.01));
            s.has_temp = true;
            s.temp_c = 25.0 + rate_c_per_s * i / 200.0;
            still += det.update(s).still ? 1 : 0;
        }
        INFO("dT/dt " << rate_c_per_s << " degC/s: still for " << still << " of 2000 samples");
        if (rate_c_per_s == 0.0)
            CHECK(still > 1800);
        else
            CHECK(still < 200);
    }
}

TEST_CASE("the external stationary hint forces the decision either way", "[detector][hint]") {
    for (int hint : {+1, -1}) {
        StationarityDetector det(StationarityOptions{}, 200.0);
        det.set_hint(hint);
        Rng rng(54);
        int still = 0;
        for (int i = 0; i < 1000; ++i) {
            ImuSample s;
            s.t_ns = int64_t(i) * 5000000;
            // Vibrating when the hint says still; quiet when it says moving.
            const double amp = hint > 0 ? 0.3 * std::sin(i * 0.7) : 0.0;
            s.gyro_rad_s = Vec3(amp + rng.normal(0, 0.01), rng.normal(0, 0.01), rng.normal(0, 0.01));
            still += det.update(s).still ? 1 : 0;
        }
        INFO("hint " << hint << ": still for " << still << " of 1000");
        if (hint > 0)
            CHECK(still > 900);
        else
            CHECK(still == 0);
    }
}

TEST_CASE("the detector's quantiles are within 0.5 % of the exact ones", "[detector]") {
    // Exact values by numerical integration of the densities.
    CHECK(chi_square_quantile(1e-4, 147) / 147 == Approx(1.49302).epsilon(0.005));
    CHECK(f_quantile(1e-4, 147, 147) == Approx(1.85774).epsilon(0.005));
    CHECK(f_quantile(1e-4, 72, 72) == Approx(2.44446).epsilon(0.005));
    CHECK(f_quantile(1e-4, 147, 1e6) == Approx(1.49302).epsilon(0.005));
    CHECK(std::isinf(f_quantile(1e-4, 147, 1)));  // beyond the approximation: no finite threshold
}

TEST_CASE("a noise remembered from an earlier boot is taken on the high side by the still tests, one told as told",
          "[detector]") {
    StationarityOptions told;
    told.gyro_noise_rad_s = 0.01;
    StationarityOptions remembered = told;
    remembered.gyro_noise_remembered = true;
    const StationarityDetector a(told, 100.0), b(remembered, 100.0);
    // Both serve the noise as it is.
    CHECK(a.gyro_noise_rad_s() == 0.01);
    CHECK(b.gyro_noise_rad_s() == 0.01);
    CHECK(a.threshold_gyro_noise_rad_s() == 0.01);
    // A learned noise from a full envelope (64 blocks of 25 samples): the
    // still tests' correction over the unbiased one, 1.93 / 1.53 in variance.
    CHECK(b.threshold_gyro_noise_rad_s() / 0.01 == Approx(1.12).epsilon(0.01));
}
