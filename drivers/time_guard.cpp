#include "drivers/time_guard.h"

namespace gyrod {

bool TimeGuard::follows(int64_t t_ns, int64_t arrival_ns, int64_t prev_t_ns, int64_t prev_arrival_ns) const {
    if (t_ns <= prev_t_ns) return false;
    const double step_s = double(t_ns - prev_t_ns) * 1e-9;
    if (arrival_ns == kNoArrival || prev_arrival_ns == kNoArrival) return step_s <= opt_.max_gap_s;
    // One-sided: a device that lags (buffered, delivered late) is not wrong;
    // one whose time runs ahead of the wall by seconds is.
    return step_s - double(arrival_ns - prev_arrival_ns) * 1e-9 <= opt_.max_ahead_s;
}

TimeGuard::Verdict TimeGuard::check(int64_t t_ns, int64_t arrival_ns) {
    if (!started_ || follows(t_ns, arrival_ns, last_t_ns_, last_arrival_ns_)) {
        started_ = true;
        last_t_ns_ = t_ns;
        last_arrival_ns_ = arrival_ns;
        candidates_ = 0;
        return Verdict::Accept;
    }
    ++time_errors_;
    if (candidates_ > 0 && follows(t_ns, arrival_ns, cand_t_ns_, cand_arrival_ns_))
        ++candidates_;
    else
        candidates_ = 1;
    cand_t_ns_ = t_ns;
    cand_arrival_ns_ = arrival_ns;
    if (candidates_ < opt_.adopt_after) return Verdict::TimeError;
    --time_errors_;  // this one is served
    ++new_bases_;
    last_t_ns_ = t_ns;
    last_arrival_ns_ = arrival_ns;
    candidates_ = 0;
    return Verdict::NewBase;
}

void TimeGuard::reset() {
    started_ = false;
    candidates_ = 0;
}

}  // namespace gyrod
