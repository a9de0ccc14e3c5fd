// One time policy for every source (docs/architecture.md, "Clocks"). A
// device timestamp must move forward, and not run ahead of the time that
// passed between arrivals by more than a tolerance (or, without arrival
// times, as in a recording, not leap beyond the longest plausible gap). A
// timestamp that goes back or jumps is a time error: that sample is not
// served, and it is counted. A stream is never blocked for good: after a few
// samples that move forward consistently among themselves in a new time base
// (a phone whose clock restarted, a recording spliced from two), that base is
// adopted and the stream goes on from there.
#pragma once
#include <cstdint>

namespace gyrod {

struct TimeGuardOptions {
    double max_ahead_s = 2.0;  // device time may outrun arrival time by this much per step (s)
    double max_gap_s = 5.0;    // without arrival times: the longest forward step that is not a jump (s)
    int adopt_after = 5;       // consistent samples in a new time base that make it the base (-)
};

class TimeGuard {
public:
    enum class Verdict {
        Accept,     // in time: serve it
        TimeError,  // back, or a jump: do not serve it (counted)
        NewBase,    // the first sample served in a newly adopted time base
    };
    static constexpr int64_t kNoArrival = -1;

    explicit TimeGuard(const TimeGuardOptions& options = {}) : opt_(options) {}
    // t_ns: the device's timestamp; arrival_ns: when it arrived (any local
    // clock), or kNoArrival.
    Verdict check(int64_t t_ns, int64_t arrival_ns);
    void reset();  // a new connection: any first time is fine

    uint64_t time_errors() const { return time_errors_; }
    uint64_t new_bases() const { return new_bases_; }

private:
    bool follows(int64_t t_ns, int64_t arrival_ns, int64_t prev_t_ns, int64_t prev_arrival_ns) const;

    TimeGuardOptions opt_;
    bool started_ = false;
    int64_t last_t_ns_ = 0, last_arrival_ns_ = kNoArrival;
    // The candidate new base: its latest sample and how many agree so far.
    int candidates_ = 0;
    int64_t cand_t_ns_ = 0, cand_arrival_ns_ = kNoArrival;
    uint64_t time_errors_ = 0, new_bases_ = 0;
};

}  // namespace gyrod
