// Hostile input, second round, against the real gyrod: one case per class an
// adversarial run broke (issue 23). Each fails on 6c95caa; run them against
// another build with GYROD_TEST_BIN=path/to/gyrod.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "support/gyrod_fixture.h"
#include "support/test_support.h"

using namespace gyrod;
using Clock = std::chrono::steady_clock;

namespace {
void write_text(const std::string& path, const std::string& text) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out << text;
}

// gyrod on a config file of its own (reloads read it again).
std::unique_ptr<test::Process> start_with_config(const test::TempDir& dir, const std::string& config,
                                                 std::vector<std::string> extra = {}) {
    write_text(dir / "gyrod.conf", config);
    std::vector<std::string> argv = {test::gyrod_bin(), "--config",    dir / "gyrod.conf", "--socket",
                                     dir / "s",         "--state-dir", dir / "state"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return std::make_unique<test::Process>(argv, dir / "log");
}

// The next line of any class but RATE and DEVICE: a reply.
std::string next_reply_line(client::Connection& c, int timeout_ms = 15000) {
    const auto until = Clock::now() + std::chrono::milliseconds(timeout_ms);
    while (Clock::now() < until) {
        auto line = c.read_line(200);
        REQUIRE(line.ok());
        if (*line && client::line_class(**line) != "RATE" && client::line_class(**line) != "DEVICE") return **line;
    }
    FAIL("no reply");
    return {};
}

// The first reply line of any class but RATE (request_reply wants a class).
std::string reply_line(client::Connection& c, const std::string& request, int timeout_ms = 15000) {
    REQUIRE(c.send(request).ok());
    INFO(request);
    return next_reply_line(c, timeout_ms);
}

std::string reload(client::Connection& c) { return reply_line(c, R"({"cmd":"reload"})"); }

size_t count_lines(const std::string& text) { return size_t(std::count(text.begin(), text.end(), '\n')); }

double cpu_seconds(pid_t pid) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
    std::string stat((std::istreambuf_iterator<char>(in)), {});
    const size_t close = stat.rfind(')');
    std::istringstream rest(stat.substr(close + 2));
    std::string field;
    unsigned long long utime = 0, stime = 0;
    for (int i = 3; i <= 15 && rest >> field; ++i) {
        if (i == 14) utime = std::stoull(field);
        if (i == 15) stime = std::stoull(field);
    }
    return double(utime + stime) / double(::sysconf(_SC_CLK_TCK));
}

int free_port(int type) {
    const int fd = ::socket(AF_INET, type, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    ::close(fd);
    return ntohs(a.sin_port);
}

// An IPv4 socket of `type` bound to `from` (any port).
int socket_from(int type, const char* from) {
    const int fd = ::socket(AF_INET, type | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    ::inet_pton(AF_INET, from, &a.sin_addr);
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    return fd;
}

sockaddr_in loopback(int port) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    return a;
}

std::string csv_line(int i) {
    char line[96];
    std::snprintf(line, sizeof line, "%.4f,0.001,0.002,0.003\n", 0.005 * i);
    return line;
}

nlohmann::json device_named(const nlohmann::json& status, const std::string& id) {
    for (const auto& d : status["devices"])
        if (d["device"] == id) return d;
    return {};
}
}  // namespace

// --- 1. No exception reaches main after startup --------------------------------

TEST_CASE("hostile2: bytes that are not UTF-8 in a config line, a URI or a device id never end gyrod",
          "[system][hostile]") {
    test::TempDir dir;
    auto gyrod = start_with_config(dir, "source = sim:seed=3\n");
    auto c = test::connect_gyrod(dir);
    write_text(dir / "gyrod.conf", "source = sim:seed=3\n\xe9t\xe9 = 1\n");
    const std::string refused = reload(c);
    INFO(refused);
    CHECK(refused.find("reload refused") != std::string::npos);
    ::kill(gyrod->pid(), SIGHUP);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    CHECK(gyrod->running());

    // A recording whose name is Latin-1: as the device id, and in STATUS's source.
    const std::string rec = dir / "rec\xe9.csv";
    std::filesystem::copy_file(std::string(GYROD_SOURCE_DIR) + "/tests/replay/still-move-still.csv", rec);
    for (const std::string& uri : {"file:" + rec + ",speed=1", "file:" + rec + ",speed=1,device=ok"}) {
        test::TempDir d2;
        auto g2 = test::start_gyrod(d2, uri);
        auto c2 = test::connect_gyrod(d2);
        const auto st = test::status_json(c2);  // valid JSON, or this throws
        INFO(test::read_file(d2 / "log"));
        REQUIRE(st["devices"].size() == 1);
        CHECK(st["devices"][0]["source"].get<std::string>().find("rec\xef\xbf\xbd.csv") != std::string::npos);
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
        test::status_json(c2);
        CHECK(g2->running());
    }
}

// 300 watchers at 8 kHz that never read, each with a second of queue: 1.2 GB
// unbounded. `prlimit` (when given) caps the address space as the adversary did.
void stuck_watchers(const std::vector<std::string>& prefix, double& max_rss_mib, bool& survived) {
    test::TempDir dir;
    std::vector<std::string> argv = prefix;
    for (const std::string& w : {test::gyrod_bin(), std::string("--socket"), dir / "s", std::string("--state-dir"),
                                 dir / "state", std::string("--source"), std::string("sim:rate=8000,seed=5"),
                                 std::string("--max-clients"), std::string("400")})
        argv.push_back(w);
    test::Process gyrod(argv, dir / "log");
    auto asker = test::connect_gyrod(dir);
    std::vector<int> stuck;
    for (int i = 0; i < 300; ++i) {
        const int fd = test::raw_connect(dir / "s");
        if (fd < 0) break;
        const std::string watch = "{\"cmd\":\"watch\"}\n";
        (void)!::write(fd, watch.data(), watch.size());
        stuck.push_back(fd);
    }
    CHECK(stuck.size() == 300);
    max_rss_mib = 0;
    survived = true;
    for (int i = 0; i < 16 && survived; ++i) {  // 4 s: before the stall timeout cuts them off
        std::this_thread::sleep_for(std::chrono::milliseconds(250));
        max_rss_mib = std::max(max_rss_mib, test::rss_mib(gyrod.pid()));
        survived = gyrod.running();
    }
    if (survived) test::status_json(asker);
    for (int fd : stuck) ::close(fd);
    INFO(test::read_file(dir / "log").substr(0, 3000));
    survived = survived && gyrod.running();
}

TEST_CASE("hostile2: clients that never read hold bounded memory, and running out costs a client, not gyrod",
          "[system][hostile]") {
    if (test::sanitized()) test::skip("a sanitized gyrod's memory is not the product's");
    double rss = 0;
    bool survived = false;
    stuck_watchers({}, rss, survived);
    std::fprintf(stderr, "300 stuck watchers at 8 kHz: gyrod's RSS at most %.0f MiB\n", rss);
    CHECK(survived);
    CHECK(rss < 256);  // every queue together holds at most max_queue_memory_bytes (128 MiB)
    if (::access("/usr/bin/prlimit", X_OK) != 0) test::skip("no /usr/bin/prlimit (util-linux)");
    stuck_watchers({"/usr/bin/prlimit", "--as=314572800", "--"}, rss, survived);
    CHECK(survived);
}

// --- 2. Every number is checked for what it is -----------------------------------

TEST_CASE("hostile2: NaN and infinity are refused for every numeric option, flag or config key", "[system][hostile]") {
    for (const char* flag : {"--client-queue", "--no-data-timeout", "--client-stall-timeout", "--calib-window",
                             "--max-bias", "--state-write-interval", "--client-idle-drop", "--transient-tau"}) {
        for (const char* value : {"nan", "inf", "-nan"}) {
            test::TempDir dir;
            auto gyrod = test::start_gyrod(dir, "sim:", {flag, value});
            bool exited = false;
            for (int i = 0; i < 100 && !(exited = !gyrod->running()); ++i)
                std::this_thread::sleep_for(std::chrono::milliseconds(50));
            INFO(flag << " " << value << ": " << test::read_file(dir / "log"));
            REQUIRE(exited);
            CHECK(gyrod->stop() != 0);  // CLI11's exit code for a bad value
            CHECK(test::read_file(dir / "log").find("not a finite number") != std::string::npos);
        }
    }
    // A config key by reload: refused, and the running configuration stays.
    test::TempDir dir;
    auto gyrod = start_with_config(dir, "source = sim:\n");
    auto c = test::connect_gyrod(dir);
    write_text(dir / "gyrod.conf", "source = sim:\nclient-queue = nan\n");
    CHECK(reload(c).find("reload refused") != std::string::npos);
    REQUIRE(c.send(R"({"cmd":"watch"})").ok());
    auto line = c.read_line(3000);
    REQUIRE((line.ok() && *line));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    CHECK(gyrod->running());
}

// --- 3. and 4. Reload: lifetimes, and the same checks as startup ------------------

TEST_CASE("hostile2: a reload that removes a member of a virtual device leaves nothing dangling", "[system][hostile]") {
    test::TempDir dir;
    const std::string three =
        "source = sim:device=a,seed=1\nsource = sim:device=b,seed=2\nsource = sim:device=c,seed=3\n"
        "virtual = arr=sim-a-s1,sim-b-s2,sim-c-s3\n";
    // The member's source goes and the virtual line with it: the array restarts over two.
    const std::string two =
        "source = sim:device=a,seed=1\nsource = sim:device=b,seed=2\nvirtual = arr=sim-a-s1,sim-b-s2\n";
    auto gyrod = start_with_config(dir, three);
    auto c = test::connect_gyrod(dir);
    auto watcher = test::connect_gyrod(dir);
    REQUIRE(watcher.send(R"({"cmd":"watch","device":"arr"})").ok());
    for (int delay_ms : {0, 50, 100, 200}) {
        std::this_thread::sleep_for(std::chrono::milliseconds(600));  // the array fuses all three
        write_text(dir / "gyrod.conf", two);
        const std::string r = reload(c);
        INFO(r);
        REQUIRE(client::line_class(r) == "RELOAD");
        std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
        const auto st = test::status_json(c);
        const auto arr = device_named(st, "arr");
        REQUIRE(arr.contains("members"));
        CHECK(arr["members"].size() == 2);
        REQUIRE(gyrod->running());
        write_text(dir / "gyrod.conf", three);
        REQUIRE(client::line_class(reload(c)) == "RELOAD");
    }
    INFO(test::read_file(dir / "log").substr(0, 4000));
    CHECK(gyrod->running());
}

TEST_CASE("hostile2: a reload refuses what startup refuses: two sources of one device", "[system][hostile]") {
    test::TempDir dir;
    const std::string twice = "source = sim:seed=4\nsource = sim:seed=4\n";
    {
        test::TempDir d0;
        auto refused = start_with_config(d0, twice);
        for (int i = 0; i < 100 && refused->running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
        CHECK(refused->stop() == 1);
    }
    auto gyrod = start_with_config(dir, "source = sim:seed=4\n");
    auto c = test::connect_gyrod(dir);
    write_text(dir / "gyrod.conf", twice);
    const std::string r = reload(c);
    INFO(r);
    CHECK(r.find("reload refused") != std::string::npos);
    CHECK(r.find("same device id") != std::string::npos);
    CHECK(test::status_json(c)["devices"].size() == 1);
}

// --- 5. Fair and bounded work on the event loop ------------------------------------

TEST_CASE("hostile2: a client flooding requests for 10 s costs a 1 kHz watcher nothing", "[system][hostile]") {
    test::TempDir dir;
    // A notification socket as systemd's, to see WATCHDOG=1 at every interval.
    const int notify = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    sockaddr_un na{};
    na.sun_family = AF_UNIX;
    std::snprintf(na.sun_path, sizeof na.sun_path, "%s", (dir / "notify").c_str());
    REQUIRE(::bind(notify, reinterpret_cast<sockaddr*>(&na), sizeof na) == 0);
    ::setenv("NOTIFY_SOCKET", (dir / "notify").c_str(), 1);
    ::setenv("WATCHDOG_USEC", "2000000", 1);
    auto gyrod = test::start_gyrod(dir, "sim:rate=1000,seed=21");
    ::unsetenv("NOTIFY_SOCKET");
    ::unsetenv("WATCHDOG_USEC");

    auto watcher = test::connect_gyrod(dir);
    REQUIRE(watcher.send(R"({"cmd":"watch"})").ok());
    auto asker = test::connect_gyrod(dir);
    std::atomic<bool> stop{false};
    std::atomic<long> flood_replies{0}, flood_sent{0};
    std::thread flood([&] {
        const int fd = test::raw_connect(dir / "s");
        ::fcntl(fd, F_SETFL, O_NONBLOCK);
        const std::string req = "{\"cmd\":\"status\"}\n";
        std::string burst;
        for (int i = 0; i < 64; ++i) burst += req;
        char buf[65536];
        size_t off = 0;
        // Requests whenever gyrod takes them, replies whenever it sends: the
        // flood is as hard on gyrod as a spinning loop. The test's own work
        // (reading the replies) yields to the watcher's: on a slow board of
        // two emulated cores it would otherwise starve the watcher, and the
        // test would measure itself, not gyrod.
        ::setpriority(PRIO_PROCESS, pid_t(::syscall(SYS_gettid)), 19);
        while (!stop) {
            pollfd p{fd, POLLIN | POLLOUT, 0};
            if (::poll(&p, 1, 50) <= 0) continue;
            if (p.revents & POLLOUT) {
                const ssize_t n = ::send(fd, burst.data() + off, burst.size() - off, MSG_NOSIGNAL);
                if (n > 0) {
                    off += size_t(n);
                    if (off == burst.size()) off = 0;
                    flood_sent += n;
                }
            }
            if (p.revents & (POLLIN | POLLHUP | POLLERR)) {
                const ssize_t r = ::read(fd, buf, sizeof buf);
                if (r == 0) break;
                if (r > 0) flood_replies += std::count(buf, buf + r, '\n');
            }
        }
        ::close(fd);
    });
    uint64_t first_seq = 0, last_seq = 0, received = 0, drops = 0;
    double worst_status_ms = 0;
    std::vector<double> pings;
    const auto start = Clock::now();
    auto next_status = start;
    while (Clock::now() - start < std::chrono::seconds(10)) {
        auto line = watcher.read_line(100);
        REQUIRE(line.ok());
        if (*line)
            if (auto r = client::parse_rate(**line)) {
                if (received++ == 0) first_seq = r->seq;
                last_seq = r->seq;
                drops = std::max<uint64_t>(drops, r->drops);
            }
        char m[256];
        for (ssize_t n; (n = ::recv(notify, m, sizeof m - 1, 0)) > 0;)
            if (std::string(m, size_t(n)).find("WATCHDOG=1") != std::string::npos)
                pings.push_back(std::chrono::duration<double>(Clock::now() - start).count());
        if (Clock::now() >= next_status) {
            next_status += std::chrono::milliseconds(250);
            const auto t0 = Clock::now();
            test::status_json(asker);
            worst_status_ms =
                std::max(worst_status_ms, std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
        }
    }
    stop = true;
    flood.join();
    ::close(notify);
    double worst_ping_gap = pings.empty() ? 10.0 : pings.front();
    for (size_t i = 1; i < pings.size(); ++i) worst_ping_gap = std::max(worst_ping_gap, pings[i] - pings[i - 1]);
    worst_ping_gap = std::max(worst_ping_gap, pings.empty() ? 10.0 : 10.0 - pings.back());
    const uint64_t expected = last_seq - first_seq + 1;
    std::fprintf(stderr,
                 "flood: %ld status replies in 10 s; watcher %llu of %llu samples, drops %llu; status worst %.1f ms; "
                 "%zu WATCHDOG=1, worst gap %.2f s\n",
                 flood_replies.load(), (unsigned long long)received, (unsigned long long)expected,
                 (unsigned long long)drops, worst_status_ms, pings.size(), worst_ping_gap);
    INFO(test::read_file(dir / "log").substr(0, 3000));
    CHECK(flood_replies > 1000);
    // On an emulated CPU (GYROD_EMULATED_CPU: the board's two TCG cores)
    // the machine cannot carry a 1 kHz watcher beside a flood at all, test
    // and gyrod together: there every record the watcher misses must be one
    // gyrod counted, and the figures are printed, not judged.
    const char* emulated = std::getenv("GYROD_EMULATED_CPU");
    if (emulated && *emulated) {
        WARN("watcher losses not judged on an emulated CPU (" << emulated << "): " << received << " of " << expected
                                                              << ", drops " << drops);
        CHECK(received + drops >= expected);
    } else {
        CHECK(drops == 0);
        CHECK(received == expected);
    }
    CHECK(worst_status_ms < 1000);  // the target is 100 ms (the note gives the figure); 1 s on a loaded day
    CHECK(worst_ping_gap < 2.0);    // WATCHDOG_USEC: every interval has its ping
}

TEST_CASE("hostile2: pipelined requests never lose a reply: the unread client's requests wait", "[system][hostile]") {
    test::TempDir dir;
    auto gyrod = test::start_gyrod(dir, "sim:seed=2");
    auto c = test::connect_gyrod(dir);
    (void)c;
    const int fd = test::raw_connect(dir / "s");
    REQUIRE(fd >= 0);
    ::fcntl(fd, F_SETFL, O_NONBLOCK);
    // As many requests as the socket takes while nobody reads the replies.
    const std::string req = "{\"cmd\":\"status\"}\n";
    long requests = 0;
    const auto until = Clock::now() + std::chrono::seconds(3);
    while (requests < 3000 && Clock::now() < until) {
        const ssize_t n = ::send(fd, req.data(), req.size(), MSG_NOSIGNAL);
        if (n == ssize_t(req.size())) {
            ++requests;
        } else {
            REQUIRE(n < 0);  // lines of 17 bytes go whole or not at all
            std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
    }
    ::shutdown(fd, SHUT_WR);
    long replies = 0, errors = 0;
    char buf[65536];
    std::string pending;
    const auto read_until = Clock::now() + std::chrono::seconds(30);
    while (Clock::now() < read_until) {
        const ssize_t n = ::read(fd, buf, sizeof buf);
        if (n == 0) break;
        if (n < 0) {
            std::this_thread::sleep_for(std::chrono::milliseconds(2));
            continue;
        }
        pending.append(buf, size_t(n));
        for (size_t nl; (nl = pending.find('\n')) != std::string::npos; pending.erase(0, nl + 1)) {
            const std::string line = pending.substr(0, nl);
            replies += client::line_class(line) == "STATUS";
            errors += client::line_class(line) == "ERROR";
        }
    }
    ::close(fd);
    std::fprintf(stderr, "pipelined: %ld requests, %ld STATUS replies, %ld errors\n", requests, replies, errors);
    CHECK(requests > 500);
    CHECK(replies == requests);
    CHECK(gyrod->running());
}

TEST_CASE("hostile2: state requests write the state only when it changed, and never stall the loop",
          "[system][hostile]") {
    // Calibrated while still, then turning: no still block refines the
    // estimate any more, so after the first request's write nothing has
    // changed, however long the 50 requests take (an emulated board is slow).
    test::TempDir dir;
    auto gyrod = test::start_gyrod(dir, "sim:seed=6,scenario=still:3+rotate:600:0.5:z");
    auto c = test::connect_gyrod(dir);
    test::watch_until_calibrated(c);
    REQUIRE(c.send(R"({"cmd":"unwatch"})").ok());
    std::string state;
    for (int i = 0; i < 200 && state != "moving"; ++i) {
        state = test::status_json(c)["devices"][0]["state"].get<std::string>();
        if (state != "moving") std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    REQUIRE(state == "moving");
    (void)reply_line(c, R"({"cmd":"state"})");  // writes the new state once
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    const uint64_t before = test::status_json(c)["state_writes"].get<uint64_t>();
    for (int i = 0; i < 50; ++i) {
        const std::string r = reply_line(c, R"({"cmd":"state"})");
        REQUIRE(client::line_class(r) == "STATE");
    }
    const auto st = test::status_json(c);
    const uint64_t after = st["state_writes"].get<uint64_t>();
    INFO(test::read_file(dir / "log").substr(0, 3000));
    CHECK(st["devices"][0]["state"] == "moving");
    CHECK(before >= 1);
    CHECK(after - before <= 1);  // 50 requests of an unchanged state are not 50 writes (the first one's may land late)
}

namespace hostile_test {
// gyrod whose open() of any path containing `match` takes `seconds`
// (support/slow_open.cpp): a frozen filesystem under part of its files; the
// first `times` such opens only, when times > 0.
std::unique_ptr<test::Process> start_on_slow_files(const test::TempDir& dir, const std::string& config,
                                                   const std::string& match, double seconds,
                                                   const std::string& log = "log", int times = 0) {
    write_text(dir / "gyrod.conf", config);
    return std::make_unique<test::Process>(
        test::preloaded(
            GYROD_SLOW_OPEN,
            {"GYROD_SLOW_OPEN_MATCH=" + match, "GYROD_SLOW_OPEN_S=" + std::to_string(seconds),
             times > 0 ? "GYROD_SLOW_OPEN_TIMES=" + std::to_string(times) : "GYROD_SLOW=all", test::gyrod_bin(),
             "--config", dir / "gyrod.conf", "--socket", dir / "s", "--state-dir", dir / "state"}),
        dir / log);
}

// `n` status requests 0.1 s apart: the longest wait for a reply (s).
double slowest_status_s(client::Connection& c, int n) {
    double slowest = 0;
    for (int i = 0; i < n; ++i) {
        const auto t0 = Clock::now();
        REQUIRE(client::line_class(reply_line(c, R"({"cmd":"status"})")) == "STATUS");
        slowest = std::max(slowest, std::chrono::duration<double>(Clock::now() - t0).count());
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return slowest;
}

// A watcher on its own thread: the longest time between two RATE lines (s).
class GapMeter {
public:
    explicit GapMeter(client::Connection& c)
        : thread_([this, &c] {
              auto last = Clock::now();
              while (!stop_) {
                  auto line = c.read_line(50);
                  if (!line.ok()) return;
                  if (!*line || client::line_class(**line) != "RATE") continue;
                  const auto now = Clock::now();
                  longest_s_ = std::max(longest_s_.load(), std::chrono::duration<double>(now - last).count());
                  last = now;
                  ++lines_;
              }
          }) {}
    ~GapMeter() { stop(); }
    void stop() {
        stop_ = true;
        if (thread_.joinable()) thread_.join();
    }
    double longest_s() const { return longest_s_; }
    uint64_t lines() const { return lines_; }

private:
    std::atomic<bool> stop_{false};
    std::atomic<double> longest_s_{0};
    std::atomic<uint64_t> lines_{0};
    std::thread thread_;
};
}  // namespace hostile_test

TEST_CASE("hostile2: a reload whose config file is on a frozen filesystem stalls no client and no watcher",
          "[system][hostile][reload]") {
    test::TempDir dir;
    constexpr double kFrozenS = 3.0;
    auto gyrod = hostile_test::start_on_slow_files(dir, "source = sim:seed=8,rate=200\n", "frozen", kFrozenS);
    auto c = test::connect_gyrod(dir), asker = test::connect_gyrod(dir), watcher = test::connect_gyrod(dir);
    REQUIRE(watcher.send(R"({"cmd":"watch"})").ok());
    std::filesystem::create_directories(dir / "gyrod.conf.d");
    write_text(dir / "gyrod.conf.d/frozen.conf", "calib-window = 2\n");  // opened only by the reload
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    hostile_test::GapMeter gaps(watcher);
    const auto asked = Clock::now();
    REQUIRE(asker.send(R"({"cmd":"reload"})").ok());
    const double slowest_status_s = hostile_test::slowest_status_s(c, 20);
    const std::string r = next_reply_line(asker);
    const double reload_s = std::chrono::duration<double>(Clock::now() - asked).count();
    gaps.stop();
    INFO(r << "\n" << test::read_file(dir / "log").substr(0, 3000));
    CHECK(client::line_class(r) == "RELOAD");
    CHECK(reload_s >= kFrozenS * 0.9);  // the file was frozen: the test means something
    // A stalled loop answers after kFrozenS; half of it leaves a loaded machine its slack.
    CHECK(slowest_status_s < kFrozenS / 2);
    CHECK(gaps.longest_s() < kFrozenS / 2);
    CHECK(gaps.lines() > 200);
    CHECK(gyrod->running());
}

namespace hostile_test {
// The boots in the device's state file.
size_t boots_stored(const test::TempDir& dir, const std::string& id) {
    for (const auto& e : std::filesystem::directory_iterator(std::string(dir / "state"))) {
        const std::string name = e.path().filename();
        if (name.find(id) == std::string::npos || e.path().extension() != ".state") continue;
        return nlohmann::json::parse(test::read_file(e.path()))["history"].size();
    }
    return 0;
}

// Watches until calibrated; the RATE lines' seq must run without a gap.
void watch_unbroken_until_calibrated(client::Connection& c) {
    REQUIRE(c.send(R"({"cmd":"watch"})").ok());
    std::optional<uint64_t> last;
    uint64_t gaps = 0;
    const auto until = Clock::now() + std::chrono::seconds(20);
    while (Clock::now() < until) {
        auto line = c.read_line(500);
        REQUIRE(line.ok());
        if (!*line) continue;
        auto r = client::parse_rate(**line);
        if (!r) continue;
        if (last && r->seq != *last + 1) ++gaps;
        last = r->seq;
        if (r->state == "calibrated") break;
    }
    CHECK(gaps == 0);
    REQUIRE(last);
}
}  // namespace hostile_test

TEST_CASE("hostile2: a state file on a frozen filesystem at the first sample stalls nothing and loses nothing",
          "[system][hostile]") {
    test::TempDir dir;
    const std::string config = "source = sim:device=frz,seed=9,scenario=boot-still\n", id = "sim-frz-s9";
    {  // Boot 1: a history of one boot.
        auto gyrod = hostile_test::start_on_slow_files(dir, config, "nothing-is-slow", 0, "log1");
        auto c = test::connect_gyrod(dir);
        test::watch_until_calibrated(c);
        REQUIRE(gyrod->stop() == 0);
    }
    REQUIRE(hostile_test::boots_stored(dir, id) == 1);
    // Boot 2: the state file takes 1 s to open, within the hold: the prior is used, no sample is lost.
    {
        auto gyrod = hostile_test::start_on_slow_files(dir, config, id, 1.0, "log2", 1);
        auto c = test::connect_gyrod(dir), w = test::connect_gyrod(dir);
        const auto t0 = Clock::now();
        REQUIRE(client::line_class(reply_line(c, R"({"cmd":"status"})")) == "STATUS");
        CHECK(std::chrono::duration<double>(Clock::now() - t0).count() < 0.5);
        hostile_test::watch_unbroken_until_calibrated(w);
        REQUIRE(gyrod->stop() == 0);
        const std::string log = test::read_file(dir / "log2");
        INFO(log.substr(0, 3000));
        CHECK(log.find("from 1 boots") != std::string::npos);  // the prior, read late, was used
        CHECK(log.find("without the stored prior") == std::string::npos);
    }
    CHECK(hostile_test::boots_stored(dir, id) == 2);
    // Boot 3: it takes 4 s, beyond the hold: calibration starts without the
    // prior, and when it comes (within late_prior_s, 10 s) the boot is
    // calibrated again from power-up with it.
    {
        auto gyrod = hostile_test::start_on_slow_files(dir, config, id, 4.0, "log3", 1);
        auto c = test::connect_gyrod(dir), w = test::connect_gyrod(dir);
        CHECK(hostile_test::slowest_status_s(c, 10) < 2.0);  // half the 4 s a stalled loop would take
        hostile_test::watch_unbroken_until_calibrated(w);
        std::this_thread::sleep_for(std::chrono::seconds(4));  // the stored state has come
        const auto s = nlohmann::json::parse(reply_line(c, R"({"cmd":"status"})"))["devices"][0];
        REQUIRE(gyrod->stop() == 0);
        const std::string log = test::read_file(dir / "log3");
        INFO(log.substr(0, 4000) << "\n" << s.dump());
        CHECK(log.find("without the stored prior for now") != std::string::npos);
        CHECK(log.find("calibrated again from power-up with its prior") != std::string::npos);
        CHECK(log.find("from 2 boots") != std::string::npos);
        CHECK(s["state"] == "calibrated");
    }
    CHECK(hostile_test::boots_stored(dir, id) == 3);
    // Boot 4: it takes 12 s, past the samples kept: the prior stays out of
    // this boot, and the history survives.
    {
        auto gyrod = hostile_test::start_on_slow_files(dir, config, id, 12.0, "log4", 1);
        auto c = test::connect_gyrod(dir), w = test::connect_gyrod(dir);
        hostile_test::watch_unbroken_until_calibrated(w);
        std::this_thread::sleep_for(std::chrono::seconds(11));  // the stored state has come
        REQUIRE(gyrod->stop() == 0);
        const std::string log = test::read_file(dir / "log4");
        INFO(log.substr(0, 4000));
        CHECK(log.find("its history is kept, this boot's prior was none") != std::string::npos);
        CHECK(log.find("calibrated again") == std::string::npos);
    }
    CHECK(hostile_test::boots_stored(dir, id) == 4);
}

// A stored state that cannot be read (EIO from a failing card, EMFILE) was
// taken for a new device, and the first write replaced its history: a lost
// calibration. Now the file is not written over until a later read gets it.
TEST_CASE("hostile2: a state file that cannot be read is not written over, and is read again", "[system][hostile]") {
    test::TempDir dir;
    const std::string id = "sim-eio-s9";
    write_text(dir / "gyrod.conf", "source = sim:device=eio,seed=9,scenario=boot-still\nstate-retry-interval = 1\n");
    const auto start = [&](const std::string& log, int failures) {
        return std::make_unique<test::Process>(
            test::preloaded(GYROD_SLOW_OPEN,
                            {"GYROD_FAIL_OPEN_MATCH=" + id + ".state", "GYROD_FAIL_OPEN_ERRNO=5",
                             "GYROD_FAIL_OPEN_TIMES=" + std::to_string(failures), test::gyrod_bin(), "--config",
                             dir / "gyrod.conf", "--socket", dir / "s", "--state-dir", dir / "state"}),
            dir / log);
    };
    for (int boot = 1; boot <= 2; ++boot) {  // a history of two boots
        auto gyrod = start("log" + std::to_string(boot), 0);
        auto c = test::connect_gyrod(dir);
        test::watch_until_calibrated(c);
        REQUIRE(gyrod->stop() == 0);
    }
    REQUIRE(hostile_test::boots_stored(dir, id) == 2);
    {  // Boot 3: the first two reads fail with EIO; calibration goes on without
        // the prior, and when a retry gets it, from power-up again with it.
        auto gyrod = start("log3", 2);
        auto c = test::connect_gyrod(dir);
        test::watch_until_calibrated(c);
        std::this_thread::sleep_for(std::chrono::seconds(4));  // the retries, 1 s apart, get it
        REQUIRE(gyrod->stop() == 0);
        const std::string log = test::read_file(dir / "log3");
        INFO(log.substr(0, 4000));
        CHECK(log.find("Input/output error") != std::string::npos);
        CHECK(log.find("the state file is not written over") != std::string::npos);
        CHECK(log.find("calibrated again from power-up with its prior") != std::string::npos);
        CHECK(log.find("from 2 boots") != std::string::npos);
    }
    CHECK(hostile_test::boots_stored(dir, id) == 3);
    {  // Boot 4: every read fails until gyrod stops: nothing is written over.
        auto gyrod = start("log4", 1000);
        auto c = test::connect_gyrod(dir);
        test::watch_until_calibrated(c);
        std::this_thread::sleep_for(std::chrono::seconds(2));
        REQUIRE(gyrod->stop() == 0);
    }
    CHECK(hostile_test::boots_stored(dir, id) == 3);
}

TEST_CASE("hostile2: out of file descriptors, accept neither spins nor floods the log", "[system][hostile]") {
    if (::access("/usr/bin/prlimit", X_OK) != 0) test::skip("no /usr/bin/prlimit (util-linux)");
    // Not under the sanitizers: UBSan's vptr check reads type info only once
    // pipe() has shown it readable (sanitizer_common's
    // IsAccessibleMemoryRange), and out of descriptors that fails. UBSan then
    // reports a false "invalid vptr" and stops gyrod. That was seen twice in
    // CI, at the state load's make_shared, and reproduced with
    // `prlimit --nofile=12` on the ASan gyrod. A suppression file cannot help:
    // reading it needs a descriptor too. The release tier runs this test.
    if (test::sanitized())
        test::skip("UBSan's vptr check needs pipe(), which fails out of descriptors (a false invalid vptr)");
    test::TempDir dir;
    test::Process gyrod({"/usr/bin/prlimit", "--nofile=48", "--", test::gyrod_bin(), "--socket", dir / "s",
                         "--state-dir", dir / "state", "--source", "sim:seed=8", "--max-clients", "200"},
                        dir / "log");
    auto asker = test::connect_gyrod(dir);
    std::vector<int> held;
    for (int i = 0; i < 80; ++i)
        if (const int fd = test::raw_connect(dir / "s"); fd >= 0) held.push_back(fd);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const size_t lines_before = count_lines(test::read_file(dir / "log"));
    const double cpu_before = cpu_seconds(gyrod.pid());
    std::this_thread::sleep_for(std::chrono::seconds(3));
    const double cpu = cpu_seconds(gyrod.pid()) - cpu_before;
    const size_t lines = count_lines(test::read_file(dir / "log")) - lines_before;
    // Once seen failing at the next line under ASan on a loaded machine (the
    // asker's send refused): what gyrod said, and whether it still ran.
    INFO(test::read_file(dir / "log"));
    REQUIRE(gyrod.running());
    test::status_json(asker);
    for (int fd : held) ::close(fd);
    std::fprintf(stderr, "EMFILE: gyrod used %.2f s of CPU in 3 s and wrote %zu log lines\n", cpu, lines);
    CHECK(cpu < 1.5);
    CHECK(lines < 20);
    CHECK(gyrod.running());
}

// --- 6. Everything a client triggers is bounded: log lines -------------------------

TEST_CASE("hostile2: clients in a loop cannot flood the log", "[system][hostile]") {
    test::TempDir dir;
    auto gyrod = test::start_gyrod(dir, "sim:seed=9");
    auto c = test::connect_gyrod(dir);
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    const size_t before = count_lines(test::read_file(dir / "log"));
    for (int i = 0; i < 300; ++i) {
        if (const int fd = test::raw_connect(dir / "s"); fd >= 0) ::close(fd);
        (void)reply_line(c, R"({"cmd":"recalibrate"})");
    }
    for (int i = 0; i < 20; ++i) (void)reply_line(c, R"({"cmd":"reload"})");
    const size_t lines = count_lines(test::read_file(dir / "log")) - before;
    std::fprintf(stderr, "log: %zu lines for 300 connections, 300 recalibrations and 20 reloads\n", lines);
    INFO(test::read_file(dir / "log").substr(0, 3000));
    CHECK(lines < 60);
}

// --- 7. A device id is any string a user can write ----------------------------------

TEST_CASE("hostile2: device ids that differ in any byte keep state files of their own", "[system][hostile]") {
    test::TempDir dir;
    const std::string long_name(300, 'x');
    const std::vector<std::string> uris = {"sim:device=a/b,seed=1,scenario=boot-still",
                                           "sim:device=a_b,seed=1,scenario=boot-still",
                                           "sim:device=" + long_name + ",seed=1,scenario=boot-still"};
    std::vector<std::string> config;
    std::string text;
    for (const auto& u : uris) text += "source = " + u + "\n";
    {
        auto gyrod = start_with_config(dir, text);
        auto c = test::connect_gyrod(dir);
        REQUIRE(c.send(R"({"cmd":"watch"})").ok());
        std::set<std::string> calibrated;
        const auto until = Clock::now() + std::chrono::seconds(20);
        while (calibrated.size() < 3 && Clock::now() < until) {
            auto line = c.read_line(500);
            REQUIRE(line.ok());
            if (*line)
                if (auto r = client::parse_rate(**line); r && r->state == "calibrated") calibrated.insert(r->device);
        }
        INFO(test::read_file(dir / "log").substr(0, 3000));
        REQUIRE(calibrated.size() == 3);  // the long id's RATE lines were served too
        for (const auto& id : calibrated) CHECK(id.size() <= 126);
    }  // stopped: each writes its state
    size_t states = 0, corrupt = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir / "state")) {
        const std::string name = e.path().filename().string();
        states += name.size() > 6 && name.compare(name.size() - 6, 6, ".state") == 0;
        corrupt += name.find(".corrupt") != std::string::npos;
        CHECK(name.size() < 200);
    }
    CHECK(states == 3);
    auto gyrod = start_with_config(dir, text);
    auto c = test::connect_gyrod(dir);
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    const std::string log = test::read_file(dir / "log");
    INFO(log.substr(0, 4000));
    size_t restored = 0;
    for (size_t p = 0; (p = log.find("restored state from", p)) != std::string::npos; ++p) ++restored;
    CHECK(restored == 3);
    CHECK(log.find("moved aside") == std::string::npos);
    CHECK(corrupt == 0);
}

// --- 10. One gyrod per state dir ----------------------------------------------------

TEST_CASE("hostile2: a second gyrod on the same state dir exits, naming the first one's pid", "[system][hostile]") {
    test::TempDir dir, other;
    auto first = test::start_gyrod(dir, "sim:seed=1");
    auto c = test::connect_gyrod(dir);
    test::Process second(
        {test::gyrod_bin(), "--socket", other / "s", "--state-dir", dir / "state", "--source", "sim:seed=2"},
        other / "log");
    bool exited = false;
    for (int i = 0; i < 100 && !(exited = !second.running()); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const std::string log = test::read_file(other / "log");
    INFO(log);
    REQUIRE(exited);
    CHECK(second.stop() == 1);
    CHECK(log.find("pid " + std::to_string(first->pid())) != std::string::npos);
    CHECK(first->running());
}

// --- 11. Network sources say who may feed them --------------------------------------

TEST_CASE("hostile2: tcp-listen: and udp: take only the peers in allow=, and count the kernel's drops",
          "[system][hostile][phone]") {
    const int tcp_port = free_port(SOCK_STREAM), udp_port = free_port(SOCK_DGRAM);
    test::TempDir dir;
    auto gyrod =
        start_with_config(dir, "source = tcp-listen:127.0.0.1:" + std::to_string(tcp_port) +
                                   ",format=csv,rate=200,allow=127.0.0.2,device=t\n"
                                   "source = udp:127.0.0.1:" +
                                   std::to_string(udp_port) + ",format=csv,rate=200,allow=127.0.0.2/32,device=u\n");
    auto c = test::connect_gyrod(dir);
    const auto peer_count = [&](const char* id, const char* key) {
        const auto d = device_named(test::status_json(c), id);
        return d.is_null() ? -1.0 : d["source_health"].value(key, -1.0);
    };
    std::string id_t, id_u;
    const nlohmann::json first = test::status_json(c);
    for (const auto& d : first["devices"])
        (d["source"].get<std::string>().rfind("tcp", 0) == 0 ? id_t : id_u) = d["device"].get<std::string>();

    // TCP: a stranger is turned away; the allowed peer is served.
    const int stranger = socket_from(SOCK_STREAM, "127.0.0.1");
    const sockaddr_in to_tcp = loopback(tcp_port);
    REQUIRE(::connect(stranger, reinterpret_cast<const sockaddr*>(&to_tcp), sizeof to_tcp) == 0);
    for (int i = 0; i < 20; ++i) (void)!::send(stranger, csv_line(i).data(), csv_line(i).size(), MSG_NOSIGNAL);
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    CHECK(peer_count(id_t.c_str(), "refused_peers") >= 1);
    CHECK(device_named(test::status_json(c), id_t)["samples"].get<uint64_t>() == 0);
    ::close(stranger);
    const int phone = socket_from(SOCK_STREAM, "127.0.0.2");
    REQUIRE(::connect(phone, reinterpret_cast<const sockaddr*>(&to_tcp), sizeof to_tcp) == 0);
    for (int i = 0; i < 200; ++i) {
        const std::string l = csv_line(i);
        (void)!::send(phone, l.data(), l.size(), MSG_NOSIGNAL);
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    CHECK(device_named(test::status_json(c), id_t)["samples"].get<uint64_t>() > 100);
    ::close(phone);

    // UDP: datagrams from a stranger are refused; a stopped gyrod's losses are counted.
    const sockaddr_in to_udp = loopback(udp_port);
    const int udp_stranger = socket_from(SOCK_DGRAM, "127.0.0.1");
    for (int i = 0; i < 20; ++i)
        (void)!::sendto(udp_stranger, csv_line(i).data(), csv_line(i).size(), 0,
                        reinterpret_cast<const sockaddr*>(&to_udp), sizeof to_udp);
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    CHECK(peer_count(id_u.c_str(), "refused_peers") >= 20);
    CHECK(device_named(test::status_json(c), id_u)["samples"].get<uint64_t>() == 0);
    ::close(udp_stranger);
    const int udp_phone = socket_from(SOCK_DGRAM, "127.0.0.2");
    ::kill(gyrod->pid(), SIGSTOP);
    for (int i = 0; i < 20000; ++i)
        (void)!::sendto(udp_phone, csv_line(i).data(), csv_line(i).size(), MSG_DONTWAIT,
                        reinterpret_cast<const sockaddr*>(&to_udp), sizeof to_udp);
    ::kill(gyrod->pid(), SIGCONT);
    std::this_thread::sleep_for(std::chrono::milliseconds(1000));
    // The kernel stamps its drop count on the datagrams queued after the drops.
    for (int i = 20000; i < 20010; ++i) {
        (void)!::sendto(udp_phone, csv_line(i).data(), csv_line(i).size(), 0,
                        reinterpret_cast<const sockaddr*>(&to_udp), sizeof to_udp);
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    const double kernel_drops = peer_count(id_u.c_str(), "kernel_drops");
    std::fprintf(stderr, "udp: 20000 datagrams to a stopped gyrod, %.0f dropped by the kernel and counted\n",
                 kernel_drops);
    CHECK(kernel_drops > 0);
    CHECK(device_named(test::status_json(c), id_u)["samples"].get<uint64_t>() > 0);
    ::close(udp_phone);
    CHECK(test::read_file(dir / "log").find("not in allow=") != std::string::npos);
}
