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
    // The accel reading is this scan's, or no older than one period of a
    // separate accel device: it is served with the gyro. (The detector may
    // use an older one; a client is never handed it as current.)
    bool accel_current = true;
};

}  // namespace gyrod
