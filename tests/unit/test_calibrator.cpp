// The calibrator's process noise from the device's noise terms.
#include <catch2/catch.hpp>
#include <cmath>

#include "model/calibrator.h"

using namespace gyrod;

TEST_CASE("B and K of the device add to the bias process noise", "[calibrator]") {
    CalibratorOptions o;
    const double floor = o.process_noise_rad_s_sqrt_s();
    CHECK(floor == Approx(o.bias_random_walk_rad_s_sqrt_s));
    o.rrw_rad_s_sqrt_s = 1e-5;
    o.bias_instability_rad_s = 1e-4;
    CHECK(o.process_noise_rad_s_sqrt_s() > 1e-5);
    CHECK(o.process_noise_rad_s_sqrt_s() == Approx(std::sqrt(floor * floor + 1e-10 + 2 * std::pow(0.664e-4, 2) / 100)));
}

TEST_CASE("nothing served is physically impossible, whatever the prior extrapolates to", "[calibrator]") {
    CalibratorOptions o;
    o.max_abs_bias_rad_s = 0.2;
    BiasPrior p;
    p.valid = true;
    p.bias_rad_s = Vec3(0.01, 0.0, 0.0);
    p.sigma_rad_s = Vec3::Constant(1e-3);
    p.has_temp_model = true;
    p.temp_slope_rad_s_per_c = Vec3::Constant(0.01);  // 10 mrad/s per degree
    p.temp_slope_sigma = Vec3::Constant(1e-4);
    p.temp_ref_c = 25;
    Calibrator cal(o, 100.0, p);
    ImuSample s;
    s.has_temp = true;
    for (int i = 0; i < 50; ++i) {
        s.t_ns = int64_t(i) * 10'000'000;
        s.temp_c = 25 + 1000.0 * (i % 2);  // 10 rad/s of bias at 1025 degC: beyond any gyro
        s.gyro_rad_s = Vec3(0.01, 0, 0);
        cal.update(s);
        const BiasEstimate& e = cal.estimate();
        REQUIRE(is_plausible(e.bias_rad_s, e.sigma_rad_s, o.max_abs_bias_rad_s));
    }
    CHECK(cal.estimate().rejected > 0);
    CHECK_FALSE(is_plausible(Vec3(0.3, 0, 0), Vec3::Constant(1e-3), 0.2));
    CHECK_FALSE(is_plausible(Vec3::Zero(), Vec3(1e-3, 0, 1e-3), 0.2));
    CHECK_FALSE(is_plausible(Vec3(NAN, 0, 0), Vec3::Constant(1e-3), 0.2));
}
