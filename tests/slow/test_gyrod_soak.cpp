// Soak: gyrod at 1 kHz for 60 s while clients join, leave and stall at random
// (fixed seed). Reading clients lose nothing; fds and memory stay bounded; the
// state file stays valid and is written at the steady-state rate only.
#include <dirent.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "daemon/state_store.h"
#include "model/base/rng.h"
#include "support/test_support.h"

using namespace gyrod;
using Clock = std::chrono::steady_clock;

namespace {
int fd_count(pid_t pid) {
    int n = 0;
    DIR* d = ::opendir(("/proc/" + std::to_string(pid) + "/fd").c_str());
    if (!d) return -1;
    while (::readdir(d)) ++n;
    ::closedir(d);
    return n - 2;
}
double rss_mib(pid_t pid) {
    std::ifstream f("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    while (std::getline(f, line))
        if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
    return -1;
}
nlohmann::json status(const std::string& socket) {
    auto c = test::connect_when_up(socket);
    REQUIRE(c.ok());
    REQUIRE(c->send(R"({"cmd":"status"})").ok());
    for (int i = 0; i < 10; ++i) {
        auto line = c->read_line(3000);
        REQUIRE(line.ok());
        if (*line && client::line_class(**line) == "STATUS") return nlohmann::json::parse(**line);
    }
    FAIL("no STATUS");
    return {};
}
}  // namespace

TEST_CASE("soak: 60 s at 1 kHz with clients joining, leaving and stalling, nothing lost, nothing leaks",
          "[system][soak][slow]") {
    test::TempDir dir;
    const std::string socket = dir / "s";
    test::Process p({GYROD_BIN, "--config", "/dev/null", "--source", "sim:seed=99,rate=1000", "--socket", socket,
                     "--state-dir", dir / "state", "--client-stall-timeout", "2", "--state-write-interval", "5"},
                    dir / "log");
    REQUIRE(test::connect_when_up(socket).ok());
    std::this_thread::sleep_for(std::chrono::seconds(2));

    std::atomic<bool> stop{false};
    std::atomic<uint64_t> received{0}, gaps{0}, reader_errors{0};
    // Two readers for the whole run: every sample, in order.
    std::vector<std::thread> readers;
    for (int r = 0; r < 2; ++r)
        readers.emplace_back([&] {
            auto c = client::Connection::connect(socket);
            if (!c.ok() || !c->send(R"({"cmd":"watch"})").ok()) {
                ++reader_errors;
                return;
            }
            uint64_t last = 0;
            bool have = false;
            while (!stop) {
                auto line = c->read_line(1000);
                if (!line.ok()) {
                    ++reader_errors;
                    return;
                }
                if (!*line) continue;
                auto rate = client::parse_rate(**line);
                if (!rate) continue;
                if (have && rate->seq != last + 1) ++gaps;
                if (rate->drops) ++gaps;
                last = rate->seq;
                have = true;
                ++received;
            }
        });
    std::this_thread::sleep_for(std::chrono::seconds(1));
    const int fds0 = fd_count(p.pid());
    const double rss0 = rss_mib(p.pid());
    const uint64_t writes0 = status(socket)["state_writes"].get<uint64_t>();

    Rng rng(2024);
    int joined = 0, stalled = 0, decimated = 0;
    std::vector<client::Connection> stuck;  // watch, never read: cut off after the stall timeout
    const auto t0 = Clock::now();
    while (Clock::now() - t0 < std::chrono::seconds(60)) {
        const double u = rng.uniform();
        auto c = client::Connection::connect(socket);
        REQUIRE(c.ok());
        ++joined;
        if (u < 0.15) {
            REQUIRE(c->send(R"({"cmd":"watch"})").ok());
            stuck.push_back(std::move(*c));
            ++stalled;
        } else if (u < 0.5) {  // watch decimated for a moment, then leave
            REQUIRE(c->send(R"({"cmd":"watch","rate":50,"format":"binary"})").ok());
            std::this_thread::sleep_for(std::chrono::milliseconds(50 + rng.next_u64() % 200));
            ++decimated;
        } else {  // ask and leave
            REQUIRE(c->send(R"({"cmd":"status"})").ok());
            (void)c->read_line(2000);
        }
        if (stuck.size() > 6) stuck.erase(stuck.begin());
        std::this_thread::sleep_for(std::chrono::milliseconds(20 + rng.next_u64() % 150));
    }
    stuck.clear();
    std::this_thread::sleep_for(std::chrono::seconds(3));  // let the server reap
    const int fds1 = fd_count(p.pid());
    const double rss1 = rss_mib(p.pid());
    const nlohmann::json st = status(socket);
    stop = true;
    for (auto& t : readers) t.join();
    const uint64_t writes = st["state_writes"].get<uint64_t>() - writes0;
    std::fprintf(stderr,
                 "soak: %d clients joined (%d stalled, %d decimated), %llu samples received by 2 readers, %llu gaps; "
                 "fds %d -> %d, RSS %.1f -> %.1f MiB, %llu state writes in 60 s\n",
                 joined, stalled, decimated, (unsigned long long)received.load(), (unsigned long long)gaps.load(), fds0,
                 fds1, rss0, rss1, (unsigned long long)writes);
    INFO(test::read_file(dir / "log").substr(0, 4000));
    CHECK(reader_errors == 0);
    CHECK(gaps == 0);
    CHECK(received > 2 * 55000);  // ~1 kHz each for ~63 s, with slack for a loaded machine
    CHECK(fds1 <= fds0 + 2);
    CHECK(rss1 < rss0 + 8.0);
    CHECK(writes <= 60 / 5 + 3);  // the steady-state rate limit held
    auto state = parse_state(test::read_file(dir / "state/sim-sim0-s99.state"));
    CHECK(state.ok());
}
