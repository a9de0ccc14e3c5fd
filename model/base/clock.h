// The clocks gyrod reads. Samples carry CLOCK_MONOTONIC nanoseconds; the
// state file carries wall time (Unix seconds). The model never reads a clock.
#pragma once
#include <time.h>

#include <cstdint>

namespace gyrod {

constexpr int64_t kNsPerSecond = 1'000'000'000;

// Now on `clock` (CLOCK_MONOTONIC, CLOCK_REALTIME, CLOCK_BOOTTIME, ...), ns.
inline int64_t clock_ns(clockid_t clock) {
    timespec ts{};
    ::clock_gettime(clock, &ts);
    return int64_t(ts.tv_sec) * kNsPerSecond + ts.tv_nsec;
}

// CLOCK_MONOTONIC, ns: the time base of every Sample.
inline int64_t monotonic_ns() { return clock_ns(CLOCK_MONOTONIC); }

// Wall time, Unix seconds: for the state file's history, never for sample times.
inline double unix_now_s() { return double(clock_ns(CLOCK_REALTIME)) * 1e-9; }

inline double ns_to_s(int64_t ns) { return double(ns) * 1e-9; }
inline int64_t s_to_ns(double s) { return int64_t(s * 1e9); }

}  // namespace gyrod
