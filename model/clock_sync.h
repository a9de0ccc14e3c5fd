// Maps a remote clock (a phone's timestamps) onto CLOCK_MONOTONIC from the
// arrival times of its samples. Transport delay is never negative, so the
// lower envelope of (arrival - remote) is offset + skew * t: the minimum per
// one-second bucket is robust to arrival jitter, and a least-squares line
// through the recent bucket minima gives offset and skew. Fixed memory.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>

namespace gyrod {

struct ClockSyncOptions {
    double bucket_s = 1.0;  // remote-time span of one minimum (s)
    int buckets = 30;       // minima kept for the fit (<= 64)
};

class ClockSync {
public:
    explicit ClockSync(const ClockSyncOptions& options = {});
    // Local time (ns, CLOCK_MONOTONIC) of a remote timestamp that arrived at arrival_ns.
    // Never later than its arrival.
    int64_t map(double remote_s, int64_t arrival_ns);
    void reset();  // a new connection: the remote clock may have changed
    double skew_ppm() const { return skew_ * 1e6; }
    bool started() const { return started_; }

private:
    void fit();
    ClockSyncOptions opt_;
    bool started_ = false;
    double remote0_s_ = 0;
    int64_t arrival0_ns_ = 0;
    struct Bucket {
        double t = 0, d = 0;  // remote time of the minimum, and the minimum of arrival - remote
    };
    std::array<Bucket, 64> done_{};
    int n_done_ = 0, head_ = 0;
    double bucket_end_ = 0;
    Bucket cur_{};
    bool cur_valid_ = false;
    double offset_ = 0, skew_ = 0;
};

}  // namespace gyrod
