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
    // Whole batches fit the buffer: a read late enough to find more than it
    // holds (seen under qemu-user on a loaded machine) still ends on a batch.
    std::array<Sample, 12 * 20> buf{};
    size_t total = 0;
    int64_t last_t = 0;
    // Poll until 5 batches came, however slow the machine: every non-empty
    // read is a multiple of 20.
    const int64_t give_up = monotonic_ns() + 30'000'000'000;
    while (total < 100 && monotonic_ns() < give_up) {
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
    CHECK(total >= 100);
    CHECK_FALSE(make_source("sim:fifo=0").ok());
}
