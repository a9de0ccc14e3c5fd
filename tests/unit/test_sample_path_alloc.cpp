// The per-sample path allocates nothing in steady state: the daemon's source
// read, calibrator (with the CNN), RATE formatting and fan-out to clients;
// and the phone and IIO sources' read paths.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include <catch2/catch.hpp>

#include "daemon/daemon.h"
#include "drivers/source.h"
#include "model/base/unique_fd.h"
#include "support/alloc_counter.h"
#include "support/test_support.h"

using namespace gyrod;

TEST_CASE("10 000 samples through the real daemon after warm-up allocate nothing", "[alloc][server]") {
    test::TempDir dir;
    DaemonOptions opt;
    opt.sources = {"sim:seed=1,speed=0,rate=1000"};  // as fast as the loop pulls
    opt.server.socket_path = dir / "s";
    opt.state.state_dir = dir / "state";
    opt.cnn_weights = GYROD_WEIGHTS;
    opt.housekeeping_period_s = 3600;  // no tick inside the measurement: it is not the sample path
    // setup() blocks SIGTERM/SIGINT for its signalfd, for the life of the
    // process as gyrod wants; give the later cases in this binary their mask back.
    struct SignalMaskGuard {
        sigset_t saved;
        SignalMaskGuard() { ::pthread_sigmask(SIG_SETMASK, nullptr, &saved); }
        ~SignalMaskGuard() { ::pthread_sigmask(SIG_SETMASK, &saved, nullptr); }
    } mask_guard;
    Daemon gyrod_daemon(opt);
    REQUIRE(gyrod_daemon.setup().ok());
    // Every way a client can watch: plain, raw, binary (both versions),
    // decimated and raw samples (gyroctl record), with accel and temperature in
    // every record, each drained after every loop turn so no queue overflows.
    std::vector<client::Connection> clients;
    for (const char* watch :
         {R"({"cmd":"watch"})", R"({"cmd":"watch","raw":true})", R"({"cmd":"watch","format":"binary"})",
          R"({"cmd":"watch","format":"binary","version":2})", R"({"cmd":"watch","rate":10})",
          R"({"cmd":"watch","samples":true})"}) {
        auto c = client::Connection::connect(opt.server.socket_path);
        REQUIRE(c.ok());
        REQUIRE(c->send(watch).ok());
        clients.push_back(std::move(*c));
    }
    char drain[1 << 16];
    uint64_t plain_lines = 0;
    auto run = [&](uint64_t samples) {
        const uint64_t until = plain_lines + samples;
        for (int turns = 0; plain_lines < until && turns < 100000; ++turns) {
            REQUIRE(gyrod_daemon.step(10));
            for (size_t i = 0; i < clients.size(); ++i)
                for (ssize_t n; (n = ::recv(clients[i].fd(), drain, sizeof drain, MSG_DONTWAIT)) > 0;)
                    if (i == 0) plain_lines += uint64_t(std::count(drain, drain + n, '\n'));
        }
        REQUIRE(plain_lines >= until);
    };
    run(3000);  // warm-up: clients accepted, calibration and the CNN's first window, queues touched
    const long before = test::allocation_count();
    run(10000);
    const long allocs = test::allocation_count() - before;
    INFO(allocs << " allocations over " << plain_lines << " lines to the plain client");
    CHECK(allocs == 0);
}

// The phone path: datagrams read, lines framed and parsed (bad ones counted,
// not logged per line), phone time mapped onto the monotonic clock.
TEST_CASE("10 000 phone lines over UDP after warm-up allocate nothing, bad lines included", "[alloc][phone]") {
    // A port the kernel says is free now.
    int port = 0;
    {
        UniqueFd probe(::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0));
        sockaddr_in any{};
        any.sin_family = AF_INET;
        any.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        socklen_t len = sizeof any;
        REQUIRE(::bind(probe.get(), reinterpret_cast<const sockaddr*>(&any), sizeof any) == 0);
        REQUIRE(::getsockname(probe.get(), reinterpret_cast<sockaddr*>(&any), &len) == 0);
        port = ntohs(any.sin_port);
    }
    auto src = make_source("udp:127.0.0.1:" + std::to_string(port) + ",format=hyperimu,rate=200");
    REQUIRE(src.ok());
    REQUIRE((*src)->open().ok());
    UniqueFd tx(::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0));
    REQUIRE(tx.valid());
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(uint16_t(port));
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(::connect(tx.get(), reinterpret_cast<const sockaddr*>(&to), sizeof to) == 0);

    std::vector<Sample> batch(64);
    uint64_t line_no = 0, got = 0;
    char line[256];
    auto run = [&](int lines) {
        for (int i = 0; i < lines; ++i, ++line_no) {
            int n;
            // One bad line in 16: NaN, garbage, a missing field.
            switch (line_no % 64) {
                case 13:
                    n = std::snprintf(line, sizeof line, "%" PRIu64 ",0.001,nan,0.003\n",
                                      1'700'000'000'000 + line_no * 5);
                    break;
                case 29: n = std::snprintf(line, sizeof line, "not a sensor line at all\n"); break;
                case 45:
                    n = std::snprintf(line, sizeof line, "%" PRIu64 ",0.001,-0.002\n", 1'700'000'000'000 + line_no * 5);
                    break;
                case 61:
                    n = std::snprintf(line, sizeof line, "%" PRIu64 ",1e400,0,0\n", 1'700'000'000'000 + line_no * 5);
                    break;
                default:
                    n = std::snprintf(line, sizeof line, "%" PRIu64 ",0.001,-0.002,0.003\n",
                                      1'700'000'000'000 + line_no * 5);
            }
            REQUIRE(::send(tx.get(), line, size_t(n), 0) == n);
            if (i % 8 == 7)  // keep the socket's receive queue short
                for (auto r = (*src)->read(batch); r.ok() && *r > 0; r = (*src)->read(batch)) got += *r;
        }
        for (auto r = (*src)->read(batch); r.ok() && *r > 0; r = (*src)->read(batch)) got += *r;
    };
    run(2000);  // warm-up: the format settled, the clock mapping fitted
    REQUIRE(got > 1500);
    const uint64_t got_before = got;
    const long before = test::allocation_count();
    run(10000);
    const long allocs = test::allocation_count() - before;
    INFO(allocs << " allocations over 10 000 lines; " << got - got_before << " samples");
    CHECK(got - got_before > 9000);
    CHECK(allocs == 0);
}

// The IIO path: the reader thread's buffer refills and scan decoding, the
// hand-off ring and the event-loop side's drain. Needs a fake device, so the
// case re-runs itself inside gyro-fake-iio's private mount namespace.
TEST_CASE("IIO: 10 000 samples through a fake device after warm-up allocate nothing", "[alloc][iio][threads]") {
    static const char* kInside = "GYROD_ALLOC_TEST_INSIDE_FAKE_IIO";
    if (std::getenv(kInside) == nullptr) {
        if (::geteuid() != 0) test::skip("fake IIO devices need root (a private mount namespace for the sysfs tree)");
        if (const char* emulator = std::getenv("GYROD_CROSS_EMULATOR"))
            test::skip(std::string("under ") + emulator +
                       " gyro-fake-iio cannot start this test again: without binfmt_misc the emulator runs one "
                       "program, and its exec of another target binary fails");
        test::TempDir dir;
        const std::string self = std::filesystem::read_symlink("/proc/self/exe");
        ::setenv(kInside, "1", 1);
        test::Process inner({std::string(GYROD_TOOLS_DIR) + "/gyro-fake-iio", "--sim", "sim:seed=5,rate=2000", "--",
                             self, Catch::getResultCapture().getCurrentTestName(), "-w", "NoTests"},
                            dir / "log");
        ::unsetenv(kInside);
        for (int i = 0; i < 1200 && inner.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
        const int code = inner.stop();
        const std::string log = test::read_file(dir / "log");
        if (code == 77) test::skip("gyro-fake-iio could not make a private mount namespace: " + log);
        INFO(log);
        REQUIRE(code == 0);
        return;
    }
    auto src = make_source("iio:");
    REQUIRE(src.ok());
    REQUIRE((*src)->open().ok());
    std::vector<Sample> batch(256);
    uint64_t got = 0;
    auto run = [&](uint64_t samples) {
        const uint64_t until = got + samples;
        for (int waits = 0; got < until && waits < 2000; ++waits) {
            pollfd p{(*src)->fd(), POLLIN, 0};
            if (::poll(&p, 1, 50) <= 0) continue;
            auto r = (*src)->read(batch);
            REQUIRE(r.ok());
            got += *r;
        }
        REQUIRE(got >= until);
    };
    run(2000);  // warm-up: buffer enabled, clock and rings settled
    const uint64_t got_before = got;
    const long before = test::allocation_count();
    run(10000);
    const long allocs = test::allocation_count() - before;
    INFO(allocs << " allocations over " << got - got_before << " samples");
    CHECK(allocs == 0);
}
