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
