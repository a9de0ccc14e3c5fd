// The offsets that put a record's CLOCK_MONOTONIC t_ns on CLOCK_REALTIME
// (what ROS stamps use) and CLOCK_BOOTTIME (Android's sensor clock):
//   realtime_ns = t_ns + realtime_offset_ns, boottime_ns = t_ns + boottime_offset_ns.
// The realtime offset steps when the wall clock is set (NTP, an RTC read
// late) and drifts while NTP slews it; the boottime offset steps after a
// suspend. ClockWatch measures both and says when either moved enough that
// clients must be told (a CLOCK line).
#pragma once
#include <time.h>

#include <cstdint>

#include "model/base/clock.h"

namespace gyrod {

struct ClockOffsets {
    int64_t realtime_offset_ns = 0, boottime_offset_ns = 0;
    int64_t measured_t_ns = 0;   // CLOCK_MONOTONIC when they were measured
    int64_t uncertainty_ns = 0;  // half the read window of the realtime measurement
};

// Reads one clock in ns (clock_ns); tests inject a clock with a step in it.
using ClockReader = int64_t (*)(clockid_t);

class ClockWatch {
public:
    explicit ClockWatch(double step_s, ClockReader reader = clock_ns)
        : step_ns_(int64_t(step_s * 1e9)), read_(reader) {}

    // Measures now: each clock read between two CLOCK_MONOTONIC reads, the
    // narrowest of three tries.
    ClockOffsets measure() const;
    // Measures, and returns true when an offset moved by step_s or more since
    // the offsets last told (the first call tells); told() is then the new one.
    bool update();
    const ClockOffsets& told() const { return told_; }

private:
    int64_t step_ns_;
    ClockReader read_;
    ClockOffsets told_;
    bool any_told_ = false;
};

}  // namespace gyrod
