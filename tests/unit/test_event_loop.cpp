// The epoll loop: dispatch by fd, modify, and handlers that remove
// themselves or each other in the middle of a dispatch.
#include <fcntl.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <catch2/catch.hpp>

#include "daemon/event_loop.h"
#include "model/base/unique_fd.h"

using namespace gyrod;

namespace {
UniqueFd ready_eventfd() {
    UniqueFd fd(::eventfd(1, EFD_NONBLOCK | EFD_CLOEXEC));
    REQUIRE(fd.valid());
    return fd;
}
}  // namespace

TEST_CASE("event loop: a readable fd runs its handler, a quiet one does not", "[event_loop]") {
    EventLoop loop;
    REQUIRE(loop.init().ok());
    UniqueFd ready = ready_eventfd();
    UniqueFd quiet(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
    int ready_calls = 0, quiet_calls = 0;
    REQUIRE(loop.add(ready.get(), EPOLLIN,
                     [&](uint32_t ev) {
                         CHECK((ev & EPOLLIN) != 0);
                         ++ready_calls;
                     })
                .ok());
    REQUIRE(loop.add(quiet.get(), EPOLLIN, [&](uint32_t) { ++quiet_calls; }).ok());
    CHECK(loop.run_once(0));
    CHECK(ready_calls == 1);
    CHECK(quiet_calls == 0);
    // A timeout with nothing ready is not an error.
    uint64_t v;
    REQUIRE(::read(ready.get(), &v, sizeof v) == sizeof v);
    CHECK(loop.run_once(10));
    CHECK(ready_calls == 1);
    CHECK_FALSE(loop.add(ready.get(), EPOLLIN, [](uint32_t) {}).ok());  // already registered
}

TEST_CASE("event loop: modify changes the events a handler is woken for", "[event_loop]") {
    EventLoop loop;
    REQUIRE(loop.init().ok());
    int fds[2];
    REQUIRE(::pipe2(fds, O_NONBLOCK | O_CLOEXEC) == 0);
    UniqueFd r(fds[0]), w(fds[1]);
    int calls = 0;
    REQUIRE(loop.add(w.get(), 0,
                     [&](uint32_t ev) {
                         CHECK((ev & EPOLLOUT) != 0);
                         ++calls;
                     })
                .ok());
    CHECK(loop.run_once(0));
    CHECK(calls == 0);
    REQUIRE(loop.modify(w.get(), EPOLLOUT).ok());
    CHECK(loop.run_once(0));
    CHECK(calls == 1);
}

TEST_CASE("event loop: a handler may remove itself and another ready fd during dispatch", "[event_loop]") {
    EventLoop loop;
    REQUIRE(loop.init().ok());
    UniqueFd a = ready_eventfd(), b = ready_eventfd();
    int a_calls = 0, b_calls = 0;
    // Whichever runs first removes both; the other must not run on a dead handler.
    auto remove_both = [&] {
        loop.remove(a.get());
        loop.remove(b.get());
    };
    REQUIRE(loop.add(a.get(), EPOLLIN,
                     [&](uint32_t) {
                         ++a_calls;
                         remove_both();
                     })
                .ok());
    REQUIRE(loop.add(b.get(), EPOLLIN,
                     [&](uint32_t) {
                         ++b_calls;
                         remove_both();
                     })
                .ok());
    CHECK(loop.run_once(0));
    CHECK(a_calls + b_calls == 1);
    CHECK(loop.run_once(0));
    CHECK(a_calls + b_calls == 1);
    loop.remove(a.get());  // removing twice is harmless
}

TEST_CASE("event loop: stop ends running()", "[event_loop]") {
    EventLoop loop;
    REQUIRE(loop.init().ok());
    CHECK(loop.running());
    loop.stop();
    CHECK_FALSE(loop.running());
}
