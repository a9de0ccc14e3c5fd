// A single-threaded epoll loop. Handlers are registered at setup and looked
// up by fd; dispatch allocates nothing.
#pragma once
#include <sys/epoll.h>

#include <cstdint>
#include <functional>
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
    bool running() const { return running_; }

private:
    UniqueFd epfd_;
    std::unordered_map<int, Handler> handlers_;
    std::vector<Handler> graveyard_;  // removed during dispatch; destroyed after it
    bool dispatching_ = false;
    bool running_ = true;
};

}  // namespace gyrod
