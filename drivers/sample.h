// The unit of data every driver produces.
#pragma once
#include <cstdint>

#include "model/types.h"

namespace gyrod {

// t_ns on CLOCK_MONOTONIC, gyro in rad/s in the body frame, optional accel
// (m/s^2) and temperature (degC), and a per-source sequence number so that
// consumers can see gaps.
struct Sample : ImuSample {
    uint64_t seq = 0;
};

}  // namespace gyrod
