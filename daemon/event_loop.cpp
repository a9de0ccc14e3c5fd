#include "daemon/event_loop.h"

#include <cerrno>
#include <cstring>

namespace gyrod {

Status EventLoop::init() {
    epfd_.reset(::epoll_create1(EPOLL_CLOEXEC));
    if (!epfd_.valid()) return make_error(errno, std::string("epoll_create1: ") + std::strerror(errno));
    handlers_.reserve(256);
    return Ok{};
}

Status EventLoop::add(int fd, uint32_t events, Handler handler) {
    epoll_event ev{};
    ev.events = events;
    ev.data.fd = fd;
    if (::epoll_ctl(epfd_.get(), EPOLL_CTL_ADD, fd, &ev) != 0)
        return make_error(errno, std::string("epoll_ctl add: ") + std::strerror(errno));
    handlers_[fd] = std::move(handler);
    return Ok{};
}

Status EventLoop::modify(int fd, uint32_t events) {
    epoll_event ev{};
    ev.events = events;
    ev.data.fd = fd;
    if (::epoll_ctl(epfd_.get(), EPOLL_CTL_MOD, fd, &ev) != 0)
        return make_error(errno, std::string("epoll_ctl mod: ") + std::strerror(errno));
    return Ok{};
}

void EventLoop::remove(int fd) {
    ::epoll_ctl(epfd_.get(), EPOLL_CTL_DEL, fd, nullptr);
    auto it = handlers_.find(fd);
    if (it == handlers_.end()) return;
    // A handler may remove itself; keep it alive until dispatch returns.
    if (dispatching_) graveyard_.push_back(std::move(it->second));
    handlers_.erase(it);
}

bool EventLoop::run_once(int timeout_ms) {
    epoll_event events[64];
    const int n = ::epoll_wait(epfd_.get(), events, 64, timeout_ms);
    if (n < 0) return errno == EINTR;
    dispatching_ = true;
    for (int i = 0; i < n; ++i) {
        auto it = handlers_.find(events[i].data.fd);
        if (it == handlers_.end()) continue;  // removed by an earlier handler in this batch
        Handler& h = it->second;
        h(events[i].events);
    }
    dispatching_ = false;
    graveyard_.clear();
    return true;
}

}  // namespace gyrod
