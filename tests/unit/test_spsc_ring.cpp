// The SPSC ring between a reader thread and the event loop.
#include <catch2/catch.hpp>
#include <thread>

#include "drivers/spsc_ring.h"

using namespace gyrod;

TEST_CASE("spsc ring: the capacity is a power of two, full and empty are told apart", "[spsc]") {
    SpscRing<int> ring(1000);
    CHECK(ring.capacity() == 1024);
    CHECK(SpscRing<int>(1).capacity() == 1);
    CHECK(SpscRing<int>(64).capacity() == 64);
    CHECK(ring.empty());
    for (int i = 0; i < 1024; ++i) REQUIRE(ring.push(i));
    CHECK_FALSE(ring.push(-1));  // full: the caller counts the loss
    int v = 0;
    for (int i = 0; i < 1024; ++i) {
        REQUIRE(ring.pop(v));
        CHECK(v == i);
    }
    CHECK_FALSE(ring.pop(v));
    CHECK(ring.empty());
}

TEST_CASE("spsc ring: a producer and a consumer thread pass a million items in order", "[spsc][threads]") {
    SpscRing<uint64_t> ring(256);
    constexpr uint64_t kItems = 1'000'000;
    std::thread producer([&] {
        for (uint64_t i = 0; i < kItems;)
            if (ring.push(i)) ++i;
    });
    uint64_t expected = 0, v = 0;
    bool in_order = true;
    while (expected < kItems)
        if (ring.pop(v)) in_order = in_order && v == expected++;
    producer.join();
    CHECK(in_order);
    CHECK(ring.empty());
}
