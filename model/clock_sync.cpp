#include "model/clock_sync.h"

#include <algorithm>
#include <cmath>

namespace gyrod {

ClockSync::ClockSync(const ClockSyncOptions& options) : opt_(options) {
    opt_.buckets = std::clamp(opt_.buckets, 2, 64);
}

void ClockSync::reset() {
    started_ = false;
    n_done_ = head_ = 0;
    cur_valid_ = false;
    offset_ = skew_ = 0;
}

int64_t ClockSync::map(double remote_s, int64_t arrival_ns) {
    if (!started_) {
        started_ = true;
        remote0_s_ = remote_s;
        arrival0_ns_ = arrival_ns;
        bucket_end_ = opt_.bucket_s;
    }
    const double t = remote_s - remote0_s_;
    const double d = double(arrival_ns - arrival0_ns_) * 1e-9 - t;
    if (t >= bucket_end_) {  // close the bucket
        if (cur_valid_) {
            done_[size_t(head_)] = cur_;
            head_ = (head_ + 1) % opt_.buckets;
            n_done_ = std::min(n_done_ + 1, opt_.buckets);
        }
        cur_valid_ = false;
        bucket_end_ = (std::floor(t / opt_.bucket_s) + 1) * opt_.bucket_s;
    }
    if (!cur_valid_ || d < cur_.d) {
        cur_ = {t, d};
        cur_valid_ = true;
    }
    fit();
    const double local = t + offset_ + skew_ * t;
    const int64_t mapped = arrival0_ns_ + int64_t(std::llround(local * 1e9));
    return std::min(mapped, arrival_ns);
}

void ClockSync::fit() {
    // Points: the finished bucket minima and the current one.
    const int n = n_done_ + (cur_valid_ ? 1 : 0);
    auto point = [&](int i) -> const Bucket& { return i < n_done_ ? done_[size_t(i)] : cur_; };
    if (n_done_ < 2) {  // under two seconds: offset only, the lowest seen
        double lo = cur_valid_ ? cur_.d : 1e300;
        for (int i = 0; i < n_done_; ++i) lo = std::min(lo, done_[size_t(i)].d);
        offset_ = lo;
        skew_ = 0;
        return;
    }
    double st = 0, sd = 0;
    for (int i = 0; i < n; ++i) {
        st += point(i).t;
        sd += point(i).d;
    }
    const double mt = st / n, md = sd / n;
    double stt = 0, std_ = 0;
    for (int i = 0; i < n; ++i) {
        stt += (point(i).t - mt) * (point(i).t - mt);
        std_ += (point(i).t - mt) * (point(i).d - md);
    }
    skew_ = stt > 0 ? std::clamp(std_ / stt, -1e-3, 1e-3) : 0;  // phones drift ppm, not per mille
    // The line through the lowest point's side: minima still carry a little delay;
    // shift down so no minimum lies below the line.
    double lowest = 1e300;
    for (int i = 0; i < n; ++i) lowest = std::min(lowest, point(i).d - (md + skew_ * (point(i).t - mt)));
    offset_ = md - skew_ * mt + lowest;
}

}  // namespace gyrod
