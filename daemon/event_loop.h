// A single-threaded epoll loop. Handlers are registered at setup and looked
// up by fd; dispatch allocates nothing. Each registration carries a serial
// number in the event, so an event for an fd that was closed and reused in
// the same batch never reaches the new owner's handler. An exception out of a
// handler (an allocation that failed) is logged and the loop turns on: no
// input may end the process.
#pragma once
#include <sys/epoll.h>

#include <cstdint>
#include <functional>
#include <mutex>
#include <unordered_map>
#include <vector>

#include "model/base/result.h"
#include "model/base/unique_fd.h"

namespace gyrod {

class EventLoop {
public:
    using Handler = std::function<void(uint32_t events)>;

    Status init();
    Status add(int fd, uint32_t events, Handler handler);
    Status modify(int fd, uint32_t events);
    void remove(int fd);
    // Waits up to timeout_ms and dispatches ready handlers. Returns false on a fatal error.
    bool run_once(int timeout_ms);
    void stop() { running_ = false; }
    // Runs `task` on the loop's thread at its next turn; callable from any
    // thread (the state writer hands results back this way). Allocates: not
    // for the sample path.
    void post(std::function<void()> task);
    bool running() const { return running_; }
    // Loop turns so far: the watchdog's proof of life.
    uint64_t turns() const { return turns_; }

private:
    struct Registration {
        Handler handler;
        uint32_t serial = 0;
    };
    static uint64_t token(int fd, uint32_t serial) { return (uint64_t(serial) << 32) | uint32_t(fd); }

    void run_posted();

    UniqueFd epfd_;
    UniqueFd post_fd_;  // eventfd: posted tasks wait
    std::mutex post_mu_;
    std::vector<std::function<void()>> posted_;
    std::unordered_map<int, Registration> handlers_;
    std::vector<Handler> graveyard_;  // removed during dispatch; destroyed after it
    uint32_t next_serial_ = 1;
    bool dispatching_ = false;
    bool running_ = true;
    uint64_t turns_ = 0;
};

}  // namespace gyrod
