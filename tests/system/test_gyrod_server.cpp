// System tier, the socket server: fd leaks, a stuck client, max-clients, the
// socket's mode and group; the real gyrod binary over its real socket.
#include <grp.h>
#include <sys/stat.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "support/gyrod_fixture.h"

using namespace gyrod;
using Clock = std::chrono::steady_clock;

TEST_CASE("200 connect/disconnect cycles leak no file descriptors", "[system][server]") {
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:seed=33");
    // Counted once gyrod has settled: calibrated and its first state written
    // (the writer opens files for a moment), with this client open throughout.
    auto steady = test::connect_gyrod(dir);
    for (int i = 0; i < 100 && test::status_json(steady)["state_writes"].get<uint64_t>() < 1; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    // A closed client's fd goes when gyrod reads its EOF: poll, do not guess
    // how long that takes (an emulated board is slow); a leak never returns.
    auto settled_fds = [&](int want) {
        int n = test::count_fds(p->pid());
        for (int i = 0; i < 100 && n != want; ++i) {
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
            n = test::count_fds(p->pid());
        }
        return n;
    };
    int before = test::count_fds(p->pid());
    for (int i = 0, last = -1; i < 20 && before != last; ++i) {  // two equal counts 200 ms apart
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
        last = before;
        before = test::count_fds(p->pid());
    }
    for (int i = 0; i < 200; ++i) {
        auto c = client::Connection::connect(dir / "s");
        REQUIRE(c.ok());
        if (i % 2) REQUIRE(c->send(R"({"cmd":"watch"})").ok());
    }
    const int after = settled_fds(before);
    INFO("fds before " << before << ", after " << after);
    CHECK(before > 0);
    CHECK(after == before);
}

TEST_CASE("a client that never reads does not delay the others, and bad requests do not either", "[system][server]") {
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:seed=34,rate=1000");
    auto stuck = test::connect_gyrod(dir);
    REQUIRE(stuck.send(R"({"cmd":"watch"})").ok());  // and never read again
    auto noisy = test::connect_gyrod(dir);
    auto reader = test::connect_gyrod(dir);
    REQUIRE(reader.send(R"({"cmd":"watch"})").ok());
    double max_gap_ms = 0;
    uint64_t last_seq = 0, lines = 0, drops = 0;
    auto prev = Clock::now();
    const auto t0 = Clock::now();
    int sent = 0;
    while (Clock::now() - t0 < std::chrono::seconds(7)) {
        if (sent < 50) {
            // Garbage, unknown commands and over-long lines from another client meanwhile.
            const char* bad[] = {"{nope", R"({"cmd":"explode"})", R"({"cmd":"watch","rate":"x"})"};
            REQUIRE(noisy.send(sent % 4 == 3 ? std::string(70000, 'z') : std::string(bad[sent % 3])).ok());
            ++sent;
        }
        auto line = reader.read_line(1000);
        REQUIRE(line.ok());
        REQUIRE(*line);
        auto r = client::parse_rate(**line);
        if (!r) continue;
        const auto now = Clock::now();
        if (lines > 0) {
            max_gap_ms = std::max(max_gap_ms, std::chrono::duration<double, std::milli>(now - prev).count());
            CHECK(r->seq == last_seq + 1);
        }
        prev = now;
        last_seq = r->seq;
        drops = r->drops;
        ++lines;
    }
    // The proof is in the sequence: every sample arrived, in order, none dropped,
    // while the stuck client's queue overflowed. Wall-clock gaps on a shared
    // 2-core machine include scheduling noise, so the bound here is loose (a
    // blocking write would stall for the whole 5 s stall timeout); the quiet-
    // machine figure (< 50 ms) is what the test prints.
    INFO(lines << " lines, max gap " << max_gap_ms << " ms");
    std::fprintf(stderr, "stuck client present: %llu lines to the reader, max gap %.1f ms\n", (unsigned long long)lines,
                 max_gap_ms);
    CHECK(lines > 5000);
    CHECK(max_gap_ms < 1000.0);
    CHECK(drops == 0);
    // The noisy client got an ERROR for each bad line and is still connected.
    int errors = 0;
    for (int i = 0; i < 50; ++i) {
        auto line = noisy.read_line(2000);
        REQUIRE(line.ok());
        if (*line && client::line_class(**line) == "ERROR") ++errors;
    }
    CHECK(errors == 50);
    // The stuck client was cut off after the stall timeout.
    CHECK(test::read_file(dir / "log").find("stalled") != std::string::npos);
}

TEST_CASE("clients beyond max-clients get an ERROR and are closed, a freed place is reusable", "[system][server]") {
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:seed=43", {"--max-clients", "3"});
    std::vector<client::Connection> held;
    for (int i = 0; i < 3; ++i) held.push_back(test::connect_gyrod(dir));
    auto extra = client::Connection::connect(dir / "s");
    REQUIRE(extra.ok());
    auto line = extra->read_line(3000);
    REQUIRE((line.ok() && *line));
    CHECK(client::line_class(**line) == "ERROR");
    CHECK((*line)->find("too many clients (max 3)") != std::string::npos);
    auto eof = extra->read_line(3000);  // then the server closes it
    CHECK_FALSE(eof.ok());
    // The held clients are still served.
    REQUIRE(held[0].send(R"({"cmd":"status"})").ok());
    auto st = held[0].read_line(3000);
    REQUIRE((st.ok() && *st));
    CHECK(client::line_class(**st) == "STATUS");
    held.pop_back();
    // The server notices the close on its next wake; retry for a moment.
    bool admitted = false;
    for (int i = 0; i < 40 && !admitted; ++i) {
        auto again = client::Connection::connect(dir / "s");
        REQUIRE(again.ok());
        auto v = again->read_line(3000);
        admitted = v.ok() && *v && client::line_class(**v) == "VERSION";
        if (!admitted) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    CHECK(admitted);
    CHECK(test::read_file(dir / "log").find("refused a client") != std::string::npos);
}

TEST_CASE("the socket is mode 0660 and owned by --socket-group, an unknown group fails at startup",
          "[system][server]") {
    test::TempDir dir;
    // A group this process may hand the socket to: its own primary group.
    const group* g = ::getgrgid(::getegid());
    if (!g) test::skip("the test process's group has no name");
    const std::string name = g->gr_name;
    auto p = test::start_gyrod(dir, "sim:seed=44", {"--socket-group", name});
    auto c = test::connect_gyrod(dir);
    struct stat st {};
    REQUIRE(::stat((dir / "s").c_str(), &st) == 0);
    CHECK((st.st_mode & 0777) == 0660);
    CHECK(st.st_gid == ::getegid());
    CHECK(S_ISSOCK(st.st_mode));

    test::TempDir dir2;
    test::Process bad({GYROD_BIN, "--socket", dir2 / "s", "--state-dir", dir2 / "state", "--source",
                       "sim:", "--socket-group", "no-such-group-gyrod"},
                      dir2 / "log");
    for (int i = 0; i < 200 && bad.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    CHECK(bad.stop() == 1);
    CHECK(test::read_file(dir2 / "log").find("socket group 'no-such-group-gyrod' does not exist") != std::string::npos);
}
