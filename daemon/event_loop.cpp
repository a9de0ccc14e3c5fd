#include "daemon/event_loop.h"

#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <exception>

#include "model/base/clock.h"
#include "model/base/log.h"

namespace gyrod {

Status EventLoop::init() {
    epfd_.reset(::epoll_create1(EPOLL_CLOEXEC));
    if (!epfd_.valid()) return errno_error("epoll_create1", errno);
    handlers_.reserve(256);
    post_fd_.reset(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
    if (!post_fd_.valid()) return errno_error("eventfd", errno);
    return add(post_fd_.get(), EPOLLIN, [this](uint32_t) { run_posted(); });
}

void EventLoop::post(std::function<void()> task) {
    {
        std::lock_guard<std::mutex> lock(post_mu_);
        posted_.push_back(std::move(task));
    }
    const uint64_t one = 1;
    (void)!::write(post_fd_.get(), &one, sizeof one);
}

void EventLoop::run_posted() {
    uint64_t count;
    (void)!::read(post_fd_.get(), &count, sizeof count);
    std::vector<std::function<void()>> tasks;
    {
        std::lock_guard<std::mutex> lock(post_mu_);
        tasks.swap(posted_);
    }
    for (auto& t : tasks) t();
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
        try {
            it->second.handler(events[i].events);
        } catch (const std::exception& e) {
            // A handler that cannot finish (out of memory) loses its event, not the process.
            static LogRateLimit limit(10.0);
            uint64_t held = 0;
            if (limit.should_log(monotonic_ns(), held))
                Logger("daemon").error("event on fd %d not handled: %s (%llu more since the last such line)", fd,
                                       e.what(), (unsigned long long)held);
        }
    }
    dispatching_ = false;
    graveyard_.clear();
    return true;
}

}  // namespace gyrod
