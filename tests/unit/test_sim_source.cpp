// The sim: source's pacing.
#include <unistd.h>

#include <array>
#include <catch2/catch.hpp>

#include "drivers/source.h"
#include "model/base/clock.h"

using namespace gyrod;

TEST_CASE("sim fifo=N hands samples out in whole batches with their own times", "[sim]") {
    auto src = make_source("sim:seed=2,rate=1000,fifo=20");
    REQUIRE(src.ok());
    REQUIRE((*src)->open().ok());
    std::array<Sample, 256> buf{};
    size_t total = 0;
    int64_t last_t = 0;
    // Poll for 120 ms of device time: every non-empty read is a multiple of 20.
    const int64_t end = monotonic_ns() + 120'000'000;
    while (monotonic_ns() < end) {
        auto n = (*src)->read(buf);
        REQUIRE(n.ok());
        CHECK(*n % 20 == 0);
        for (size_t i = 0; i < *n; ++i) {
            CHECK(buf[i].seq == total + i);
            CHECK(buf[i].t_ns > last_t);
            if (i > 0) CHECK(buf[i].t_ns - buf[i - 1].t_ns == 1'000'000);
            last_t = buf[i].t_ns;
        }
        total += *n;
        ::usleep(3000);
    }
    CHECK(total >= 80);  // at least 4 batches in 120 ms, even on a loaded machine
    CHECK_FALSE(make_source("sim:fifo=0").ok());
}
