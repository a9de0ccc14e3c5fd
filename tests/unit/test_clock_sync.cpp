// Mapping a phone's clock onto CLOCK_MONOTONIC from arrival times.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "model/base/rng.h"
#include "model/clock_sync.h"

using namespace gyrod;

TEST_CASE("clock mapping: 200 ppm skew and 5 ms half-normal jitter map within 2 ms after 10 s", "[phone][clock]") {
    Rng rng(3);
    ClockSync sync;
    const int64_t local0 = 5'000'000'000;
    std::vector<double> err_ms;
    int64_t last = 0;
    for (int i = 0; i < 200 * 30; ++i) {
        const int64_t t_true = local0 + int64_t(i) * 5'000'000;
        const double phone_s = 86523.0 + double(t_true - local0) * 1e-9 * (1 + 200e-6);
        const double u1 = std::max(rng.uniform(), 1e-12), u2 = rng.uniform();
        const double jitter = std::abs(std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2)) * 5e-3;
        const int64_t arrival = t_true + 100'000 + int64_t(jitter * 1e9);
        const int64_t mapped = sync.map(phone_s, arrival);
        CHECK(mapped <= arrival);
        if (i > 0) CHECK(mapped > last - 2'000'000);
        last = mapped;
        if (i > 200 * 10) err_ms.push_back(std::abs(double(mapped - t_true)) * 1e-6);
    }
    std::sort(err_ms.begin(), err_ms.end());
    INFO("median " << err_ms[err_ms.size() / 2] << " ms, max " << err_ms.back() << " ms, skew " << sync.skew_ppm());
    CHECK(err_ms[err_ms.size() / 2] < 2.0);
    CHECK(err_ms.back() < 5.0);
    CHECK(sync.skew_ppm() == Approx(-200).margin(20));
}
