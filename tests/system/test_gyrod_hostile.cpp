// Hostile and broken input against the real gyrod, one case per class an
// adversarial run broke: connect churn, time jumps on a phone stream, a
// --socket path that is not a socket, half-closed clients, file: times and
// values, files that are not regular or too large, and idle clients.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "support/gyrod_fixture.h"
#include "support/test_support.h"

using namespace gyrod;
using Clock = std::chrono::steady_clock;

namespace {
using test::raw_connect;
using test::rss_mib;
using test::sanitized;

nlohmann::json first_device(client::Connection& c) { return test::status_json(c)["devices"][0]; }

// Polls STATUS until pred(device 0) or the timeout; returns the last device.
template <typename Pred>
nlohmann::json wait_device(client::Connection& c, Pred pred, double timeout_s = 10) {
    const auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
    nlohmann::json d = first_device(c);
    while (!pred(d) && Clock::now() < until) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        d = first_device(c);
    }
    return d;
}
}  // namespace

TEST_CASE("hostile: a client connecting and closing in a loop costs a 1 kHz watcher nothing", "[system][hostile]") {
    test::TempDir dir;
    auto gyrod = test::start_gyrod(dir, "sim:rate=1000,seed=21");
    auto watcher = test::connect_gyrod(dir);
    REQUIRE(watcher.send(R"({"cmd":"watch"})").ok());
    auto asker = test::connect_gyrod(dir);
    std::atomic<bool> stop{false};
    std::atomic<long> connects{0};
    std::thread churn([&] {
        while (!stop) {
            const int fd = raw_connect(dir / "s");
            if (fd >= 0) {
                ::close(fd);
                ++connects;
            }
        }
    });
    const double seconds = 10;
    uint64_t first_seq = 0, last_seq = 0, received = 0;
    double worst_status_ms = 0, max_rss = 0;
    const auto start = Clock::now();
    auto next_status = start;
    while (Clock::now() - start < std::chrono::duration<double>(seconds)) {
        auto line = watcher.read_line(200);
        REQUIRE(line.ok());
        if (*line) {
            if (auto r = client::parse_rate(**line)) {
                if (received++ == 0) first_seq = r->seq;
                last_seq = r->seq;
            }
        }
        if (Clock::now() >= next_status) {
            next_status += std::chrono::milliseconds(500);
            const auto t0 = Clock::now();
            test::status_json(asker);
            worst_status_ms =
                std::max(worst_status_ms, std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
            max_rss = std::max(max_rss, rss_mib(gyrod->pid()));
        }
    }
    stop = true;
    churn.join();
    const uint64_t expected = last_seq - first_seq + 1;
    std::fprintf(stderr,
                 "churn: %ld connects in %.0f s; watcher got %llu of %llu samples (%llu lost); status worst %.1f ms; "
                 "RSS at most %.1f MiB\n",
                 connects.load(), seconds, (unsigned long long)received, (unsigned long long)expected,
                 (unsigned long long)(expected - received), worst_status_ms, max_rss);
    INFO(test::read_file(dir / "log").substr(0, 4000));
    CHECK(connects > 1000);
    if (!sanitized())
        CHECK(received == expected);  // not one sample lost
    else
        CHECK(double(received) >= 0.95 * double(expected));  // sanitized gyrod and churn share 2 cores
    CHECK(received > 1000 * seconds * 0.5);
    // Bounds a slow day cannot break: the figures above are what to compare.
    CHECK(worst_status_ms < 2000);
    if (!sanitized()) CHECK(max_rss < 32);
    CHECK(gyrod->running());
}

TEST_CASE("hostile: a phone line stamped 1e6 s ahead, and a phone clock that restarts, do not stop the stream",
          "[system][hostile][phone]") {
    test::TempDir dir;
    const int port = 41000 + int(::getpid() % 10000);
    auto gyrod = test::start_gyrod(dir, "udp:127.0.0.1:" + std::to_string(port) + ",format=csv,rate=200,device=jump");
    auto c = test::connect_gyrod(dir);
    const int udp = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(uint16_t(port));
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    auto send_line = [&](double t) {
        char line[128];
        const int n = std::snprintf(line, sizeof line, "%.4f,0.01,-0.02,0.005\n", t);
        ::sendto(udp, line, size_t(n), 0, reinterpret_cast<sockaddr*>(&to), sizeof to);
    };
    // 1 s at 200 Hz; the far-future line; 1 s more; then the clock restarts at 0.
    auto play = [&](double t0, int n) {
        for (int i = 0; i < n; ++i) {
            send_line(t0 + i * 0.005);
            std::this_thread::sleep_for(std::chrono::microseconds(5000));
        }
    };
    play(500, 200);
    send_line(500 + 1e6);
    play(501, 200);
    const uint64_t before_restart = first_device(c)["samples"].get<uint64_t>();
    play(0, 400);
    const auto d = wait_device(
        c, [&](const nlohmann::json& dev) { return dev["samples"].get<uint64_t>() >= before_restart + 390; });
    ::close(udp);
    INFO(d.dump());
    INFO(test::read_file(dir / "log"));
    CHECK(d["samples"].get<uint64_t>() >= before_restart + 390);    // the stream went on after the restart
    CHECK(d["source_health"]["time_errors"].get<uint64_t>() >= 5);  // the far line and the 4 before adoption
    CHECK(d["source_health"]["time_errors"].get<uint64_t>() <= 10);
    CHECK(test::read_file(dir / "log").find("following its new time base") != std::string::npos);
}

TEST_CASE("hostile: --socket on a regular file, a state file or a live gyrod's socket is refused, nothing deleted",
          "[system][hostile]") {
    test::TempDir dir;
    {
        std::ofstream(dir / "notes.txt") << "keep me\n";
        test::Process p({GYROD_BIN, "--socket", dir / "notes.txt", "--state-dir", dir / "state", "--source", "sim:"},
                        dir / "log1");
        for (int i = 0; i < 100 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
        INFO(test::read_file(dir / "log1"));
        CHECK(p.stop() != 0);
        CHECK(test::read_file(dir / "notes.txt") == "keep me\n");
        CHECK(test::read_file(dir / "log1").find("not a socket") != std::string::npos);
    }
    auto first = test::start_gyrod(dir, "sim:seed=5");
    auto c = test::connect_gyrod(dir);
    test::TempDir other;
    test::Process second({GYROD_BIN, "--socket", dir / "s", "--state-dir", other / "state", "--source", "sim:"},
                         other / "log");
    for (int i = 0; i < 100 && second.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    INFO(test::read_file(other / "log"));
    CHECK(second.stop() != 0);
    // The first one still serves on its socket, and new clients reach it.
    CHECK(first_device(c)["samples"].get<uint64_t>() > 0);
    CHECK(test::connect_when_up(dir / "s", 2).ok());
}

// A client that waits for the path and connects at once (as a shell script's
// `while [ ! -S ... ]` loop does) must not find a socket that is not yet
// listening: listen() is held back 1 s by the shim, which made the old gyrod
// refuse such a client with ECONNREFUSED for that whole second.
TEST_CASE("hostile: the socket path appears only once gyrod accepts on it, a stale one is replaced",
          "[system][hostile]") {
    test::TempDir dir;
    const std::string path = dir / "s";
    SECTION("no socket before") {}
    SECTION("a stale socket before, its gyrod killed") {
        const int stale = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
        sockaddr_un a{};
        a.sun_family = AF_UNIX;
        std::snprintf(a.sun_path, sizeof a.sun_path, "%s", path.c_str());
        REQUIRE(::bind(stale, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
        ::close(stale);  // the file stays, and nothing listens on it
    }
    struct stat st {};
    const bool had_stale = ::lstat(path.c_str(), &st) == 0;
    const auto started = Clock::now();
    test::Process gyrod(test::preloaded(GYROD_SLOW_OPEN, {"GYROD_SLOW_LISTEN_S=1", test::gyrod_bin(), "--socket", path,
                                                          "--state-dir", dir / "state", "--source", "sim:seed=8"}),
                        dir / "log");
    // Wait for the path to be free (gyrod removes the stale socket first), then
    // for a socket there, and connect the moment it is. (Not by inode: a new
    // socket can get the stale one's number.)
    int fd = -1;
    bool seen_free = !had_stale;
    while (Clock::now() - started < std::chrono::seconds(20) && gyrod.running()) {
        if (::lstat(path.c_str(), &st) != 0) {
            seen_free = true;
        } else if (seen_free && S_ISSOCK(st.st_mode)) {
            fd = raw_connect(path);
            break;
        }
        std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
    const double seen_after_s = std::chrono::duration<double>(Clock::now() - started).count();
    INFO(test::read_file(dir / "log"));
    INFO("the path appeared after " << seen_after_s << " s");
    REQUIRE(gyrod.running());
    CHECK(fd >= 0);  // the first connect to the new path is accepted
    if (fd >= 0) {
        // Its VERSION line: gyrod is serving, past the staging name's removal.
        const timeval timeout{10, 0};
        ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
        char buf[256];
        CHECK(::read(fd, buf, sizeof buf) > 0);
        ::close(fd);
    }
    CHECK(seen_after_s >= 1.0);  // the path stayed away while listen() was held back (a slow day only adds)
    // Nothing but the socket (and the state) is left in the directory: no staging name.
    int entries = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
        const auto name = e.path().filename().string();
        INFO(name);
        CHECK((name == "s" || name == "state" || name == "log"));
        ++entries;
    }
    CHECK(entries == 3);
    if (had_stale) CHECK(test::read_file(dir / "log").find("replaced a stale socket") != std::string::npos);
}

TEST_CASE("hostile: a client that half-closes after its request still gets the reply", "[system][hostile]") {
    test::TempDir dir;
    auto gyrod = test::start_gyrod(dir, "sim:seed=6");
    test::connect_gyrod(dir);  // up
    const int fd = raw_connect(dir / "s");
    REQUIRE(fd >= 0);
    const std::string req = "{\"cmd\":\"status\"}\n{\"cmd\":\"devices\"}\n";
    REQUIRE(::write(fd, req.data(), req.size()) == ssize_t(req.size()));
    ::shutdown(fd, SHUT_WR);  // as `printf ... | socat - UNIX-CONNECT:` does
    std::string got;
    char buf[4096];
    for (;;) {
        const ssize_t n = ::read(fd, buf, sizeof buf);
        if (n <= 0) break;
        got.append(buf, size_t(n));
    }
    ::close(fd);
    INFO(got);
    CHECK(got.find("\"class\":\"VERSION\"") != std::string::npos);
    CHECK(got.find("\"class\":\"STATUS\"") != std::string::npos);
    CHECK(got.find("\"class\":\"DEVICES\"") != std::string::npos);
}

TEST_CASE("hostile: file: rows back in time, far ahead or absurd are counted and skipped, the replay goes on",
          "[system][hostile][file]") {
    test::TempDir dir;
    {
        std::ofstream f(dir / "rec.csv");
        f << "t_s,gyro_x (rad/s),gyro_y (rad/s),gyro_z (rad/s)\n";
        for (int i = 0; i < 1000; ++i) {
            f << i * 0.005 << ",0.01,-0.02,0.005\n";
            if (i == 300) f << "0.5,0.01,-0.02,0.005\n";               // back
            if (i == 400) f << "1000000,0.01,-0.02,0.005\n";           // far ahead
            if (i == 500) f << (i * 0.005 + 0.001) << ",1e308,0,0\n";  // absurd value
        }
    }
    auto gyrod = test::start_gyrod(dir, "file:" + (dir / "rec.csv") + ",speed=4");
    auto c = test::connect_gyrod(dir);
    const auto d = wait_device(c, [](const nlohmann::json& dev) { return dev["samples"].get<uint64_t>() >= 1000; });
    INFO(d.dump());
    CHECK(d["samples"].get<uint64_t>() == 1000);  // every good row, none of the bad
    CHECK(d["source_health"]["time_errors"].get<uint64_t>() == 2);
    CHECK(d["source_health"]["rows_skipped_time"].get<double>() == 2);
    CHECK(d["absurd"].get<uint64_t>() == 1);
    CHECK(d["state"] != "no-data");
}

TEST_CASE("hostile: a FIFO as the state file and a 2 GB sparse recording are clear errors, gyrod serves on",
          "[system][hostile][file]") {
    test::TempDir dir;
    ::mkdir((dir / "state").c_str(), 0700);
    REQUIRE(::mkfifo((dir / "state/sim-sim0-s8.state").c_str(), 0600) == 0);
    {
        const int fd = ::open((dir / "huge.csv").c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
        REQUIRE(fd >= 0);
        REQUIRE(::ftruncate(fd, off_t(2) << 30) == 0);
        ::close(fd);
    }
    test::Process gyrod({GYROD_BIN, "--socket", dir / "s", "--state-dir", dir / "state", "--source", "sim:seed=8",
                         "--source", "file:" + (dir / "huge.csv")},
                        dir / "log");
    auto c = test::connect_gyrod(dir);  // startup did not hang on the FIFO
    const auto st = test::status_json(c);
    INFO(st.dump());
    INFO(test::read_file(dir / "log"));
    REQUIRE(st["devices"].size() == 2);
    CHECK(st["devices"][1]["state"] == "no-data");
    CHECK(st["devices"][1]["source_health"]["last_error"].get<std::string>().find("huge.csv") != std::string::npos);
    const auto sim = wait_device(c, [](const nlohmann::json& dev) { return dev["samples"].get<uint64_t>() > 100; });
    CHECK(sim["samples"].get<uint64_t>() > 100);
    // The state is read off the event loop: its error is logged when that read ends, not by the first STATUS.
    std::string log = test::read_file(dir / "log");
    for (int i = 0; i < 100 && log.find("not a regular file") == std::string::npos; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        log = test::read_file(dir / "log");
    }
    CHECK(log.find("not a regular file") != std::string::npos);
    CHECK(log.find("larger than the limit") != std::string::npos);
    CHECK(gyrod.running());
}

TEST_CASE("hostile: silent clients holding every place give one up to a new client after client-idle-drop",
          "[system][hostile]") {
    test::TempDir dir;
    auto gyrod = test::start_gyrod(dir, "sim:seed=9", {"--max-clients", "4", "--client-idle-drop", "2"});
    { auto up = test::connect_gyrod(dir); }  // up; its place is free again at once
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    std::vector<int> silent;
    for (int i = 0; i < 4; ++i) {
        const int fd = raw_connect(dir / "s");
        REQUIRE(fd >= 0);
        silent.push_back(fd);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2500));
    auto c = test::connect_when_up(dir / "s", 3);
    REQUIRE(c.ok());
    auto v = c->read_line(3000);
    REQUIRE((v.ok() && *v));
    INFO(**v);
    CHECK(client::line_class(**v) == "VERSION");
    CHECK(test::status_json(*c)["devices"].size() == 1);
    for (int fd : silent) ::close(fd);
    CHECK(test::read_file(dir / "log").find("its place given to a new client") != std::string::npos);
}
