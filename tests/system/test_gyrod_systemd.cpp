// System tier: gyrod as a systemd service. Socket activation through the
// real systemd-socket-activate, READY/STATUS/WATCHDOG on a test-owned
// NOTIFY_SOCKET, the unit files through systemd-analyze, and the install tree.
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <thread>

#include "model/base/unique_fd.h"
#include "support/test_support.h"

using namespace gyrod;
using Clock = std::chrono::steady_clock;

namespace {
std::string run_capture(const std::string& cmd, int& status) {
    std::string out;
    FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
    if (!p) {
        status = -1;
        return out;
    }
    char buf[4096];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
    const int st = ::pclose(p);
    status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    return out;
}

bool have(const char* tool) {
    int st = 0;
    run_capture(std::string("command -v ") + tool, st);
    return st == 0;
}

// A datagram socket standing in for systemd's notification socket.
struct NotifySocket {
    UniqueFd fd;
    std::string path;
    explicit NotifySocket(const std::string& p) : path(p) {
        fd.reset(::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0));
        sockaddr_un a{};
        a.sun_family = AF_UNIX;
        std::snprintf(a.sun_path, sizeof a.sun_path, "%s", path.c_str());
        REQUIRE(::bind(fd.get(), reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
        timeval tv{0, 100000};
        ::setsockopt(fd.get(), SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    }
    // Messages received within `seconds`, each with its arrival time.
    std::vector<std::pair<double, std::string>> collect(double seconds, Clock::time_point t0) {
        std::vector<std::pair<double, std::string>> out;
        const auto end = Clock::now() + std::chrono::duration<double>(seconds);
        char buf[4096];
        while (Clock::now() < end) {
            const ssize_t n = ::recv(fd.get(), buf, sizeof buf, 0);
            if (n > 0)
                out.emplace_back(std::chrono::duration<double>(Clock::now() - t0).count(), std::string(buf, size_t(n)));
        }
        return out;
    }
};
}  // namespace

TEST_CASE("systemd: socket activation, READY=1, STATUS=, and WATCHDOG=1 while the loop turns, data or not",
          "[system][systemd]") {
    if (!have("systemd-socket-activate")) test::skip("systemd-socket-activate is not installed");
    test::TempDir dir;
    NotifySocket notify(dir / "notify");
    const int port = 30000 + int(::getpid() % 20000);
    // The phone streams for 4 s, then stops: the source stalls, and gyrod serves on.
    test::Process phone({std::string(GYROD_TOOLS_DIR) + "/gyro-phone-sim", "--format", "sensorstream", "--to",
                         "udp:127.0.0.1:" + std::to_string(port), "--seconds", "4", "--sim", "sim:seed=3,rate=200"},
                        dir / "phone.log");
    const auto t0 = Clock::now();
    test::Process act(
        {"/usr/bin/systemd-socket-activate", "-l", dir / "activated.sock", "--fdname=gyrod", "-E",
         "NOTIFY_SOCKET=" + (dir / "notify"), "-E", "WATCHDOG_USEC=1000000", GYROD_BIN, "--config", "/dev/null",
         "--source", "udp:127.0.0.1:" + std::to_string(port) + ",format=sensorstream,rate=200", "--socket",
         dir / "own.sock", "--state-dir", dir / "state"},
        dir / "gyrod.log");
    // systemd-socket-activate starts gyrod on the first connection.
    auto c = test::connect_when_up(dir / "activated.sock");
    INFO(test::read_file(dir / "gyrod.log"));
    REQUIRE(c.ok());
    auto v = c->read_line(5000);
    REQUIRE((v.ok() && *v));
    CHECK(client::line_class(**v) == "VERSION");
    const auto msgs = notify.collect(8.0, t0);
    INFO(test::read_file(dir / "gyrod.log"));
    CHECK(test::read_file(dir / "gyrod.log").find("serving on the socket systemd passed") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir / "own.sock"));  // it used the passed socket, not its own

    bool ready = false, status_clients = false, no_data_status = false;
    std::vector<double> pings;
    for (const auto& [t, m] : msgs) {
        if (m.find("READY=1") != std::string::npos) ready = true;
        if (m.find("STATUS=") != std::string::npos && m.find("client") != std::string::npos) status_clients = true;
        if (m.find("STATUS=") != std::string::npos && m.find("no-data") != std::string::npos) no_data_status = true;
        if (m.find("WATCHDOG=1") != std::string::npos) pings.push_back(t);
    }
    std::string all;
    for (const auto& [t, m] : msgs) all += std::to_string(t) + ": " + m + "\n";
    INFO(all);
    CHECK(ready);
    CHECK(status_clients);
    CHECK(no_data_status);  // the stall is a state, told to systemd
    // Pings at half the 1 s interval all along: before, during and after the stall.
    REQUIRE(pings.size() >= 8);
    CHECK(pings.back() > 6.5);
    for (size_t i = 1; i < pings.size(); ++i) CHECK(pings[i] - pings[i - 1] < 0.9);
}

// On a loaded emulated board gyrod took more than 2 s from its activation to
// its VERSION line, and gyroctl, which waited 2 s, gave up (board CI, stop 39).
TEST_CASE("systemd: gyroctl waits for a socket-activated gyrod that takes seconds to start", "[system][systemd]") {
    if (!have("systemd-socket-activate")) test::skip("systemd-socket-activate is not installed");
    test::TempDir dir;
    constexpr double kStartDelay_s = 5;  // beyond the old 2 s, well inside kConnectTimeoutMs
    static_assert(kStartDelay_s * 1000 < client::kConnectTimeoutMs);
    test::Process act(
        {"/usr/bin/systemd-socket-activate", "-l", dir / "activated.sock", "--fdname=gyrod", "/bin/sh", "-c",
         "sleep " + std::to_string(int(kStartDelay_s)) + " && exec \"$0\" \"$@\"", GYROD_BIN, "--config", "/dev/null",
         "--source", "sim:seed=5", "--socket", dir / "own.sock", "--state-dir", dir / "state"},
        dir / "gyrod.log");
    // The first connection starts the slow start; gyroctl comes right behind it.
    const auto t0 = Clock::now();
    auto first = test::connect_when_up(dir / "activated.sock");
    REQUIRE(first.ok());
    int status = -1;
    const std::string out = run_capture(
        std::string(GYROD_TOOLS_DIR) + "/gyroctl --socket " + (dir / "activated.sock") + " --json status", status);
    const double waited_s = std::chrono::duration<double>(Clock::now() - t0).count();
    INFO("gyroctl said: " << out << "\ngyrod's log:\n" << test::read_file(dir / "gyrod.log"));
    CHECK(status == 0);
    CHECK(out.find("\"class\":\"STATUS\"") != std::string::npos);
    CHECK(waited_s > kStartDelay_s - 1);  // it was the slow start gyroctl waited out
}

TEST_CASE("systemd: a tcp-listen source without a peer keeps the watchdog fed, a stopped loop does not",
          "[system][systemd]") {
    test::TempDir dir;
    NotifySocket notify(dir / "notify");
    const int port = 30000 + int((::getpid() + 7) % 20000);
    const auto t0 = Clock::now();
    ::setenv("NOTIFY_SOCKET", (dir / "notify").c_str(), 1);
    ::setenv("WATCHDOG_USEC", "1000000", 1);
    test::Process gyrod(
        {GYROD_BIN, "--config", "/dev/null", "--source", "tcp-listen:127.0.0.1:" + std::to_string(port) + ",format=csv",
         "--socket", dir / "s", "--state-dir", dir / "state"},
        dir / "gyrod.log");
    ::unsetenv("NOTIFY_SOCKET");
    ::unsetenv("WATCHDOG_USEC");
    // Three seconds of no peer at all, then the loop stopped for two, then on again.
    auto before = notify.collect(3.0, t0);
    ::kill(gyrod.pid(), SIGSTOP);
    auto stopped = notify.collect(2.0, t0);
    ::kill(gyrod.pid(), SIGCONT);
    auto after = notify.collect(2.0, t0);
    auto count = [](const std::vector<std::pair<double, std::string>>& m) {
        int n = 0;
        for (const auto& [t, s] : m) n += s.find("WATCHDOG=1") != std::string::npos;
        return n;
    };
    INFO(test::read_file(dir / "gyrod.log"));
    CHECK(count(before) >= 4);
    CHECK(count(stopped) <= 1);  // one may have been on its way when the signal came
    CHECK(count(after) >= 3);
    CHECK(gyrod.running());
}

TEST_CASE("systemd: the unit files verify, the service reloads by SIGHUP, and its exposure is at most 2.0",
          "[system][systemd]") {
    if (!have("systemd-analyze")) test::skip("systemd-analyze is not installed");
    test::TempDir dir;
    // verify wants ExecStart= to exist: point it at the built binary.
    std::ifstream in(std::string(GYROD_SOURCE_DIR) + "/systemd/gyrod.service");
    std::string unit((std::istreambuf_iterator<char>(in)), {});
    unit = std::regex_replace(unit, std::regex("/usr/sbin/gyrod"), GYROD_BIN);
    std::ofstream(dir / "gyrod.service") << unit;
    std::ifstream win(std::string(GYROD_SOURCE_DIR) + "/systemd/gyrod-wait-calibrated.service");
    std::string wait_unit((std::istreambuf_iterator<char>(win)), {});
    wait_unit =
        std::regex_replace(wait_unit, std::regex("/usr/bin/gyroctl"), std::string(GYROD_TOOLS_DIR) + "/gyroctl");
    std::ofstream(dir / "gyrod-wait-calibrated.service") << wait_unit;
    for (const char* f : {"gyrod.socket", "gyrod-calibrated.target"})
        std::filesystem::copy_file(std::string(GYROD_SOURCE_DIR) + "/systemd/" + f, dir / f);
    int st = 0;
    // Documentation=man:... is checked below against the pages built beside
    // the binaries, not through man(1), whose lookup depends on the machine.
    const std::string verify =
        run_capture("systemd-analyze verify --man=no " + (dir / "gyrod.service") + " " + (dir / "gyrod.socket") + " " +
                        (dir / "gyrod-wait-calibrated.service") + " " + (dir / "gyrod-calibrated.target"),
                    st);
    INFO(verify);
    CHECK(st == 0);
    CHECK(verify.find("gyrod") == std::string::npos);  // no complaint names our units
    CHECK(unit.find("ExecReload=/bin/kill -HUP $MAINPID") != std::string::npos);
    CHECK(unit.find("Documentation=man:gyrod(8)") != std::string::npos);
    const std::regex man_ref("man:([a-z.-]+)\\(([0-9])\\)");
    int pages = 0;
    for (const std::string& text : {unit, wait_unit})
        for (auto it = std::sregex_iterator(text.begin(), text.end(), man_ref); it != std::sregex_iterator(); ++it) {
            const std::string page = std::string(GYROD_BUILD_DIR) + "/man/man" + (*it)[2].str() + "/" + (*it)[1].str() +
                                     "." + (*it)[2].str();
            INFO(page);
            CHECK(std::filesystem::is_regular_file(page));
            ++pages;
        }
    CHECK(pages >= 3);
    const std::string sec = run_capture(
        "systemd-analyze security --offline=yes " + std::string(GYROD_SOURCE_DIR) + "/systemd/gyrod.service", st);
    std::smatch m;
    REQUIRE(std::regex_search(sec, m, std::regex("Overall exposure level for gyrod.service: ([0-9.]+)")));
    const double exposure = std::stod(m[1]);
    std::fprintf(stderr, "systemd-analyze security: exposure %.1f\n", exposure);
    INFO(sec);
    CHECK(exposure <= 2.0);
}

TEST_CASE("cmake --install into a DESTDIR puts everything in its FHS place", "[system][install]") {
    test::TempDir dir;
    int st = 0;
    const std::string out =
        run_capture("DESTDIR=" + dir.path() + " cmake --install " + std::string(GYROD_BUILD_DIR), st);
    INFO(out);
    REQUIRE(st == 0);
    // Relative to the configured prefix (/usr by default) and sysconfdir (/etc then).
    const std::string prefix = std::string(GYROD_INSTALL_PREFIX).substr(1),
                      etc = std::string(GYROD_INSTALL_SYSCONFDIR).substr(1);
    for (const std::string f :
         {"sbin/gyrod", "bin/gyroctl", "bin/gyro-sim", "bin/gyro-phone-sim", "bin/gyro-fake-iio",
          "lib/systemd/system/gyrod.service", "lib/systemd/system/gyrod.socket",
          "lib/systemd/system/gyrod-wait-calibrated.service", "lib/systemd/system/gyrod-calibrated.target",
          "lib/udev/rules.d/70-gyrod.rules", "lib/sysusers.d/gyrod.conf", "lib/tmpfiles.d/gyrod.conf",
          "share/gyrod/gyrod-cnn.json", "share/doc/gyrod/README.md"}) {
        INFO(prefix + "/" + f);
        CHECK(std::filesystem::exists(dir / (prefix + "/" + f)));
    }
    CHECK(std::filesystem::exists(dir / (etc + "/gyrod/gyrod.conf")));
    struct stat s {};
    REQUIRE(::stat((dir / (prefix + "/sbin/gyrod")).c_str(), &s) == 0);
    CHECK((s.st_mode & S_IXUSR) != 0);
    const std::string unit = test::read_file(dir / (prefix + "/lib/systemd/system/gyrod.service"));
    CHECK(unit.find("ExecStart=" + std::string(GYROD_INSTALL_PREFIX) + "/sbin/gyrod --config " +
                    GYROD_INSTALL_SYSCONFDIR + "/gyrod/gyrod.conf") != std::string::npos);
    // The installed config is one gyrod accepts.
    test::Process p({GYROD_BIN, "--config", dir / (etc + "/gyrod/gyrod.conf"), "--print-config"}, dir / "pc.log");
    for (int i = 0; i < 100 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    CHECK(p.stop() == 0);
    CHECK(test::read_file(dir / "pc.log").find("source = iio:") != std::string::npos);
}

TEST_CASE("GPIO lines that do not exist: a clear error and serving on, or a startup failure when required",
          "[system][gpio]") {
    test::TempDir dir;
    {
        test::Process p(
            {GYROD_BIN, "--config", "/dev/null", "--source", "sim:seed=5", "--socket", dir / "s", "--state-dir",
             dir / "state", "--gpio-led", "gpiochip-none:4", "--gpio-button", "NO_SUCH_BUTTON"},
            dir / "log");
        auto c = test::connect_when_up(dir / "s");
        REQUIRE(c.ok());
        auto v = c->read_line(3000);
        REQUIRE((v.ok() && *v));
        const std::string log = test::read_file(dir / "log");
        INFO(log);
        CHECK(log.find("status LED: gpio gpiochip-none:4: cannot open chip 'gpiochip-none'") != std::string::npos);
        CHECK(log.find("recalibrate button: gpio line named 'NO_SUCH_BUTTON' not found") != std::string::npos);
        CHECK(log.find("running without it") != std::string::npos);
    }
    test::Process p({GYROD_BIN, "--config", "/dev/null", "--source", "sim:seed=5", "--socket", dir / "s2",
                     "--state-dir", dir / "state", "--gpio-led", "gpiochip-none:4", "--gpio-required"},
                    dir / "log2");
    for (int i = 0; i < 200 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(25));
    CHECK(p.stop() == 1);
    CHECK(test::read_file(dir / "log2").find("gpio-required is set") != std::string::npos);
}

TEST_CASE("logging: <N> prefixes only where stderr is the stream JOURNAL_STREAM names", "[system][systemd]") {
    // JOURNAL_STREAM is inherited by whatever a user session starts: a gyrod
    // run from a terminal there must still write plain lines.
    test::TempDir dir;
    const std::string log = dir / "log";
    std::ofstream(log).close();
    struct stat st {};
    REQUIRE(::stat(log.c_str(), &st) == 0);
    const std::string own = std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
    const std::string other = std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino + 1);
    for (const std::string& stream : {other, own}) {
        DYNAMIC_SECTION("JOURNAL_STREAM=" << (stream == own ? "its stderr" : "another stream")) {
            test::Process p({"/usr/bin/env", "JOURNAL_STREAM=" + stream, GYROD_BIN, "--config", "/dev/null", "--source",
                             "sim:seed=4", "--socket", dir / "s", "--state-dir", dir / "state"},
                            log);
            auto c = test::connect_when_up(dir / "s");
            REQUIRE(c.ok());
            const pid_t pid = p.pid();
            p.stop();
            const std::string text = test::read_file(log);
            INFO(text);
            const bool plain = text.rfind("gyrod: ", 0) == 0 && text.find("\n<") == std::string::npos;
            if (stream == other) {
                CHECK(text.find("serving on") != std::string::npos);
                CHECK(plain);
            } else if (::access("/run/systemd/journal/socket", W_OK) != 0) {
                // No journald to send to natively: the stream form, every line.
                CHECK(text.find("serving on") != std::string::npos);
                CHECK(std::regex_search(text, std::regex("^<[0-7]>")));
                CHECK(text.find("gyrod: ") == std::string::npos);
            } else {
                // A machine with journald (the emulated board): sent natively,
                // so the lines are in the journal with their fields, not here.
                CHECK(text.find("serving on") == std::string::npos);
                if (!have("journalctl")) test::skip("journald runs, but there is no journalctl to read it");
                if (::geteuid() != 0) test::skip("journald runs: reading gyrod's entries back needs root");
                std::string journal;
                for (int i = 0; i < 50 && journal.find("serving on") == std::string::npos; ++i) {
                    int st = 0;
                    journal = run_capture(
                        "journalctl --no-pager -o cat GYROD_CATEGORY=daemon _PID=" + std::to_string(pid), st);
                    if (journal.find("serving on") == std::string::npos)
                        std::this_thread::sleep_for(std::chrono::milliseconds(100));
                }
                INFO(journal);
                CHECK(journal.find("serving on") != std::string::npos);
            }
        }
    }
}
