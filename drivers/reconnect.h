// What every source that can lose its device shares: the backoff between
// reconnect attempts, and the device's health as status shows it.
//
// Backoff: the first retry after `initial_s`, doubling to `max_s`, back to
// the start once a connection holds.
//
// LinkHealth: connected or not, the counters (reconnects, stalls, overruns,
// time errors) and the last fault. A fault is logged when it is new (not on
// every retry of the same one); a recovery is logged once. Thread-safe: an
// IIO reader thread writes it while the event loop reads it for status.
#pragma once
#include <cstdint>
#include <mutex>
#include <string>

#include "drivers/source.h"
#include "model/base/log.h"

namespace gyrod {

class Backoff {
public:
    Backoff(double initial_s, double max_s) : initial_s_(initial_s), max_s_(max_s), next_s_(initial_s) {}
    // The delay before the coming attempt; the one after it is twice as long.
    double next_s() {
        const double d = next_s_;
        next_s_ = std::min(next_s_ * 2, max_s_);
        return d;
    }
    void reset() { next_s_ = initial_s_; }
    double peek_s() const { return next_s_; }

private:
    double initial_s_, max_s_, next_s_;
};

class LinkHealth {
public:
    explicit LinkHealth(Logger log, bool connected = true) : log_(std::move(log)) { h_.connected = connected; }

    // Lost, or could not connect: `what` says why, `then` what happens next.
    void fault(const std::string& what, const char* then = "serving on, retrying", LogLevel level = LogLevel::Error);
    // Not connected, and not a fault: waiting for a peer to connect.
    void waiting(const std::string& what);
    // Connected (again): counts a reconnect after a fault and logs `how`.
    void connected(const std::string& how);
    void count_stall();
    void count_overruns(uint64_t n);
    void count_time_error();
    bool is_connected() const;
    SourceHealth snapshot() const;
    const Logger& log() const { return log_; }
    void set_subject(const std::string& subject);

private:
    Logger log_;
    mutable std::mutex mu_;
    SourceHealth h_;
    bool ever_connected_ = false;
};

}  // namespace gyrod
