#pragma once
#include <time.h>

#include <cstdint>

namespace gyrod {

inline int64_t monotonic_ns() {
    timespec ts{};
    ::clock_gettime(CLOCK_MONOTONIC, &ts);
    return int64_t(ts.tv_sec) * 1000000000ll + ts.tv_nsec;
}

}  // namespace gyrod
