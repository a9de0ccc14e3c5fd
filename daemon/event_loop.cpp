#include "daemon/event_loop.h"

#include <cerrno>
#include <cstring>

namespace gyrod {

Status EventLoop::init() {
    epfd_.reset(::epoll_create1(EPOLL_CLOEXEC));
    if (!epfd_.valid()) return errno_error("epoll_create1", errno);
    handlers_.reserve(256);
    return Ok{};
}

Status EventLoop::add(int fd, uint32_t events, Handler handler) {
    if (handlers_.count(fd)) return make_error(EEXIST, "epoll_ctl add: fd " + std::to_string(fd) + " is registered");
    const uint32_t serial = next_serial_++;
    epoll_event ev{};
    ev.events = events;
    ev.data.u64 = token(fd, serial);
    if (::epoll_ctl(epfd_.get(), EPOLL_CTL_ADD, fd, &ev) != 0) return errno_error("epoll_ctl add", errno);
    handlers_[fd] = {std::move(handler), serial};
    return Ok{};
}

Status EventLoop::modify(int fd, uint32_t events) {
    auto it = handlers_.find(fd);
    if (it == handlers_.end())
        return make_error(ENOENT, "epoll_ctl mod: fd " + std::to_string(fd) + " is not registered");
    epoll_event ev{};
    ev.events = events;
    ev.data.u64 = token(fd, it->second.serial);
    if (::epoll_ctl(epfd_.get(), EPOLL_CTL_MOD, fd, &ev) != 0) return errno_error("epoll_ctl mod", errno);
    return Ok{};
}

void EventLoop::remove(int fd) {
    ::epoll_ctl(epfd_.get(), EPOLL_CTL_DEL, fd, nullptr);
    auto it = handlers_.find(fd);
    if (it == handlers_.end()) return;
    // A handler may remove itself; keep it alive until dispatch returns.
    if (dispatching_) graveyard_.push_back(std::move(it->second.handler));
    handlers_.erase(it);
}

bool EventLoop::run_once(int timeout_ms) {
    epoll_event events[64];
    const int n = ::epoll_wait(epfd_.get(), events, 64, timeout_ms);
    ++turns_;
    if (n < 0) return errno == EINTR;
    dispatching_ = true;
    for (int i = 0; i < n; ++i) {
        const int fd = int(uint32_t(events[i].data.u64));
        const uint32_t serial = uint32_t(events[i].data.u64 >> 32);
        auto it = handlers_.find(fd);
        // Removed by an earlier handler in this batch, or the fd was reused since.
        if (it == handlers_.end() || it->second.serial != serial) continue;
        it->second.handler(events[i].events);
    }
    dispatching_ = false;
    graveyard_.clear();
    return true;
}

}  // namespace gyrod
