// The real gyrod binary for the system tier: start it in a temp dir, connect,
// watch until calibrated.
#pragma once
#include <dirent.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "support/test_support.h"

namespace gyrod::test {

// The gyrod under test: $GYROD_TEST_BIN (an older build, to show that a test
// fails on it), else the one built with the tests.
inline std::string gyrod_bin() {
    const char* other = std::getenv("GYROD_TEST_BIN");
    return other && *other ? other : GYROD_BIN;
}

// gyrod serving `source` on dir/s with its state in dir/state and its log in dir/log.
inline std::unique_ptr<Process> start_gyrod(const TempDir& dir, const std::string& source,
                                            std::vector<std::string> extra = {}) {
    std::vector<std::string> argv = {gyrod_bin(),   "--socket", dir / "s", "--state-dir",
                                     dir / "state", "--source", source};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return std::make_unique<Process>(argv, dir / "log");
}

// A tool run to its end (at most timeout_s), its output in `log`; its exit code.
inline int run_tool(const std::vector<std::string>& argv, const std::string& log, double timeout_s = 30) {
    Process p(argv, log);
    for (int i = 0; i < int(timeout_s * 20) && p.running(); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    return p.stop();
}

// Connected to dir/s, past the VERSION line.
inline client::Connection connect_gyrod(const TempDir& dir) {
    auto c = connect_when_up(dir / "s");
    INFO(read_file(dir / "log"));
    REQUIRE(c.ok());
    auto v = c->read_line(3000);
    REQUIRE((v.ok() && *v));
    return std::move(*c);
}

// Watches until `calibrated`; returns the first RATE and the sample time (s) it took.
inline std::pair<client::Rate, double> watch_until_calibrated(client::Connection& c) {
    REQUIRE(c.send(R"({"cmd":"watch"})").ok());
    std::optional<client::Rate> first;
    const auto start = std::chrono::steady_clock::now();
    while (std::chrono::steady_clock::now() - start < std::chrono::seconds(15)) {
        auto line = c.read_line(1000);
        REQUIRE(line.ok());
        if (!*line) continue;
        auto r = client::parse_rate(**line);
        if (!r) continue;
        if (!first) first = r;
        if (r->state == "calibrated") return {*first, double(r->t_ns - first->t_ns) * 1e-9};
    }
    FAIL("never calibrated");
    return {};
}

// The next binary record of a binary watch. DEVICE events and CLOCK lines
// come between records as JSON lines (docs/protocol.md): each is taken and
// kept in `lines` if given, never read as part of a record.
inline std::string next_binary_record(client::Connection& c, int timeout_ms,
                                      std::vector<std::string>* lines = nullptr) {
    for (;;) {
        auto first = c.peek(timeout_ms);
        REQUIRE(first.ok());
        REQUIRE(*first);
        if (**first != '{') break;
        auto line = c.read_line(timeout_ms);
        REQUIRE((line.ok() && *line));
        if (lines) lines->push_back(**line);
    }
    auto rec = c.read_record(timeout_ms);
    REQUIRE((rec.ok() && *rec));
    return **rec;
}

// Sends `request` and returns the first reply line of `want_class` (RATE lines skipped).
inline std::string request_reply(client::Connection& c, const std::string& request, const std::string& want_class,
                                 int timeout_ms = 5000) {
    REQUIRE(c.send(request).ok());
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < until) {
        auto line = c.read_line(200);
        REQUIRE(line.ok());
        if (*line && client::line_class(**line) == want_class) return **line;
    }
    FAIL("no " << want_class << " reply to " << request);
    return {};
}

// gyrod's STATUS reply.
inline nlohmann::json status_json(client::Connection& c) {
    return nlohmann::json::parse(request_reply(c, R"({"cmd":"status"})", "STATUS"));
}

// A raw connection to a Unix socket path (no VERSION read); -1 on failure.
inline int raw_connect(const std::string& path) {
    const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof a.sun_path, "%s", path.c_str());
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
        ::close(fd);
        return -1;
    }
    return fd;
}

inline double rss_mib(pid_t pid) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/status");
    for (std::string line; std::getline(in, line);)
        if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
    return -1;
}

inline int count_fds(pid_t pid) {
    int n = 0;
    DIR* d = ::opendir(("/proc/" + std::to_string(pid) + "/fd").c_str());
    if (!d) return -1;
    while (::readdir(d)) ++n;
    ::closedir(d);
    return n;
}

}  // namespace gyrod::test
