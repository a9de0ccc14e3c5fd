// The logger: one line per message, the journal's priority prefix, debug per
// category, and repeated messages collapsed.
#include <fcntl.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <string>

#include "model/base/log.h"

using namespace gyrod;

namespace {
// What the logger writes to stderr while `fn` runs.
template <class Fn>
std::string captured(Fn&& fn) {
    int p[2];
    REQUIRE(::pipe2(p, O_CLOEXEC) == 0);
    const int saved = ::dup(2);
    ::dup2(p[1], 2);
    fn();
    ::dup2(saved, 2);
    ::close(saved);
    ::close(p[1]);
    std::string out;
    char buf[4096];
    for (ssize_t n; (n = ::read(p[0], buf, sizeof buf)) > 0;) out.append(buf, size_t(n));
    ::close(p[0]);
    return out;
}
}  // namespace

TEST_CASE("log: a line names its level and subject, and a newline cannot forge a second line", "[log]") {
    const Logger server("server");
    const Logger dev("iio", "iio-bmi160");
    const Logger bare("daemon", "");
    CHECK(captured([&] { server.info("client %d connected", 3); }) == "gyrod: info: server: client 3 connected\n");
    CHECK(captured([&] { dev.warn("stalled"); }) == "gyrod: warning: iio-bmi160: stalled\n");
    CHECK(captured([&] { bare.error("startup failed"); }) == "gyrod: error: startup failed\n");
    CHECK(captured([&] { server.notice("a\nb"); }) == "gyrod: notice: server: a b\n");
}

TEST_CASE("log: debug lines only for the categories asked for", "[log]") {
    const Logger iio("iio"), server("server");
    CHECK(captured([&] { iio.debug("x"); }).empty());
    set_log_debug_categories("iio");
    CHECK(captured([&] { iio.debug("x"); }) == "gyrod: debug: iio: x\n");
    CHECK(captured([&] { server.debug("y"); }).empty());
    set_log_debug_categories("all");
    CHECK_FALSE(captured([&] { server.debug("y"); }).empty());
    set_log_debug_categories("");
    set_log_verbose(true);
    CHECK_FALSE(captured([&] { server.debug("y"); }).empty());
    set_log_verbose(false);
}

TEST_CASE("log: a rate limit lets one line through per interval and counts the rest", "[log]") {
    LogRateLimit limit(10.0);
    uint64_t held = 0;
    CHECK(limit.should_log(0, held));
    CHECK(held == 0);
    for (int i = 1; i <= 5; ++i) CHECK_FALSE(limit.should_log(int64_t(i) * 1'000'000'000, held));
    CHECK(limit.should_log(10'000'000'000, held));
    CHECK(held == 5);
    CHECK_FALSE(limit.should_log(11'000'000'000, held));
}
