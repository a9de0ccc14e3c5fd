#include "daemon/clock_offsets.h"

#include <cstdlib>

namespace gyrod {

namespace {
// The offset of `clock` from CLOCK_MONOTONIC, and half the window it was read in.
void offset_of(ClockReader read, clockid_t clock, int64_t& offset_ns, int64_t& half_window_ns) {
    half_window_ns = INT64_MAX;
    for (int attempt = 0; attempt < 3; ++attempt) {
        const int64_t before = read(CLOCK_MONOTONIC);
        const int64_t other = read(clock);
        const int64_t after = read(CLOCK_MONOTONIC);
        const int64_t half = (after - before) / 2;
        if (half < half_window_ns) {
            half_window_ns = half;
            offset_ns = other - (before + half);
        }
    }
}
}  // namespace

ClockOffsets ClockWatch::measure() const {
    ClockOffsets o;
    int64_t unused = 0;
    offset_of(read_, CLOCK_REALTIME, o.realtime_offset_ns, o.uncertainty_ns);
    offset_of(read_, CLOCK_BOOTTIME, o.boottime_offset_ns, unused);
    o.measured_t_ns = read_(CLOCK_MONOTONIC);
    return o;
}

bool ClockWatch::update() {
    const ClockOffsets now = measure();
    const bool moved = !any_told_ || std::llabs(now.realtime_offset_ns - told_.realtime_offset_ns) >= step_ns_ ||
                       std::llabs(now.boottime_offset_ns - told_.boottime_offset_ns) >= step_ns_;
    if (moved) {
        told_ = now;
        any_told_ = true;
    }
    return moved;
}

}  // namespace gyrod
