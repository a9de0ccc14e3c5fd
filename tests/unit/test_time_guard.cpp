// The one time policy every source shares (drivers/time_guard.h).
#include <catch2/catch.hpp>

#include "drivers/time_guard.h"

using namespace gyrod;
using V = TimeGuard::Verdict;

namespace {
constexpr int64_t kMs = 1000000, kS = 1000000000;
}  // namespace

TEST_CASE("time guard: a steady stream passes, a step back is a time error, the stream goes on", "[time]") {
    TimeGuard g;
    for (int i = 0; i < 10; ++i) CHECK(g.check(i * 5 * kMs, i * 5 * kMs) == V::Accept);
    CHECK(g.check(40 * kMs, 50 * kMs) == V::TimeError);  // back (a reordered line)
    CHECK(g.check(50 * kMs, 50 * kMs) == V::Accept);
    CHECK(g.time_errors() == 1);
    CHECK(g.new_bases() == 0);
}

TEST_CASE("time guard: one line stamped a million seconds ahead is dropped, not followed", "[time]") {
    TimeGuard g;
    int64_t t = 0;
    for (; t < 100 * kMs; t += 5 * kMs) REQUIRE(g.check(t, t) == V::Accept);
    CHECK(g.check(t + 1000000 * kS, t) == V::TimeError);
    for (int i = 0; i < 20; ++i, t += 5 * kMs) CHECK(g.check(t, t) == V::Accept);
    CHECK(g.time_errors() == 1);
}

TEST_CASE("time guard: a clock that restarts becomes the new base after 5 consistent samples", "[time]") {
    TimeGuard g;
    int64_t arrival = 0;
    for (int i = 0; i < 100; ++i, arrival += 5 * kMs) REQUIRE(g.check(1000 * kS + i * 5 * kMs, arrival) == V::Accept);
    for (int i = 0; i < 4; ++i, arrival += 5 * kMs) CHECK(g.check(i * 5 * kMs, arrival) == V::TimeError);
    CHECK(g.check(4 * 5 * kMs, arrival) == V::NewBase);
    arrival += 5 * kMs;
    CHECK(g.check(5 * 5 * kMs, arrival) == V::Accept);
    CHECK(g.time_errors() == 4);
    CHECK(g.new_bases() == 1);
}

TEST_CASE("time guard: a device that lags its arrivals is fine, one that runs seconds ahead is not", "[time]") {
    TimeGuard g;
    REQUIRE(g.check(0, 0) == V::Accept);
    // Buffered: 10 s of arrival for 10 ms of device time.
    CHECK(g.check(10 * kMs, 10 * kS) == V::Accept);
    // 3 s of device time within 10 ms of arrival: ahead by more than 2 s.
    CHECK(g.check(3 * kS + 10 * kMs, 10 * kS + 10 * kMs) == V::TimeError);
    // A pause the wall saw too: 30 s on both clocks.
    CHECK(g.check(30 * kS, 40 * kS) == V::Accept);
}

TEST_CASE("time guard: without arrival times, a leap beyond 5 s is a jump, and reset() takes any start", "[time]") {
    TimeGuard g;
    REQUIRE(g.check(0, TimeGuard::kNoArrival) == V::Accept);
    CHECK(g.check(4 * kS, TimeGuard::kNoArrival) == V::Accept);
    CHECK(g.check(10 * kS, TimeGuard::kNoArrival) == V::TimeError);
    CHECK(g.check(4 * kS + kMs, TimeGuard::kNoArrival) == V::Accept);
    g.reset();
    CHECK(g.check(-100 * kS, TimeGuard::kNoArrival) == V::Accept);
}

TEST_CASE("time guard: alternating garbage never adopts a base of its own", "[time]") {
    TimeGuard g;
    int64_t t = 0;
    for (int i = 0; i < 200; ++i, t += 5 * kMs) {
        REQUIRE(g.check(t, t) == V::Accept);
        // Random far-off stamps between the good ones do not agree with each other.
        CHECK(g.check((i % 2 ? 1 : -1) * (i + 1) * 1000 * kS, t) == V::TimeError);
    }
    CHECK(g.new_bases() == 0);
}
