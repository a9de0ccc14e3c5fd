// System tier: restart, second boot, recalibrate, fd leaks, a stuck client,
// corrupt state; the real gyrod binary over its real socket.
#include <dirent.h>
#include <grp.h>
#include <sys/stat.h>
#include <sched.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>
#include <nlohmann/json.hpp>

#include "daemon/state_store.h"
#include "model/base/rng.h"
#include "support/test_support.h"

using namespace gyrod;
using Clock = std::chrono::steady_clock;

namespace {
std::unique_ptr<test::Process> start(const test::TempDir& dir, const std::string& source, std::vector<std::string> extra = {}) {
    std::vector<std::string> argv = {GYROD_BIN, "--socket", dir / "s", "--state-dir", dir / "state", "--source", source};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return std::make_unique<test::Process>(argv, dir / "log");
}

client::Connection connect(const test::TempDir& dir) {
    auto c = test::connect_when_up(dir / "s");
    INFO(test::read_file(dir / "log"));
    REQUIRE(c.ok());
    auto v = c->read_line(3000);
    REQUIRE((v.ok() && *v));
    return std::move(*c);
}

// Watches until `calibrated`; returns the first RATE and the sample time (s) it took.
std::pair<client::Rate, double> until_calibrated(client::Connection& c) {
    REQUIRE(c.send(R"({"cmd":"watch"})").ok());
    std::optional<client::Rate> first;
    const auto start = Clock::now();
    while (Clock::now() - start < std::chrono::seconds(15)) {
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

int count_fds(pid_t pid) {
    int n = 0;
    DIR* d = ::opendir(("/proc/" + std::to_string(pid) + "/fd").c_str());
    if (!d) return -1;
    while (::readdir(d)) ++n;
    ::closedir(d);
    return n;
}
}  // namespace

TEST_CASE("restart restores the bias, and the second boot calibrates faster thanks to the prior", "[system][state]") {
    test::TempDir dir;
    const std::vector<std::string> opts = {"--repeatability", "2e-4"};
    double first_s = 0;
    double stored_x = 0;
    {
        auto p = start(dir, "sim:seed=31,boot=0,repeat=1e-4", opts);
        auto c = connect(dir);
        auto [rate, t] = until_calibrated(c);
        CHECK(rate.state != "calibrated");
        first_s = t;
        REQUIRE(p->stop() == 0);
        auto st = nlohmann::json::parse(test::read_file(dir / "state/sim-sim0-s31.state"));
        stored_x = st["bias_rad_s"][0].get<double>();
        REQUIRE(st["history"].size() == 1);
    }
    {
        auto p = start(dir, "sim:seed=31,boot=1,repeat=1e-4", opts);
        auto c = connect(dir);
        auto [rate, t] = until_calibrated(c);
        // Served at once from the stored state.
        CHECK(rate.state == "prior");
        CHECK(rate.bias[0] == Approx(stored_x).margin(1e-12));
        INFO("first boot " << first_s << " s, second boot " << t << " s to calibrated");
        CHECK(t < first_s);
        REQUIRE(p->stop() == 0);
        auto st = nlohmann::json::parse(test::read_file(dir / "state/sim-sim0-s31.state"));
        CHECK(st["history"].size() == 2);
        // A good prior finishes before a CNN-sized window: prior fused with still blocks.
        CHECK((st["method"] == "kalman" || st["method"] == "fused"));
    }
}

TEST_CASE("recalibrate restarts the flow and calibrates again", "[system]") {
    test::TempDir dir;
    auto p = start(dir, "sim:seed=32");
    auto c = connect(dir);
    until_calibrated(c);
    REQUIRE(c.send(R"({"cmd":"recalibrate"})").ok());
    bool left = false, back = false, acked = false;
    const auto t0 = Clock::now();
    while (!back && Clock::now() - t0 < std::chrono::seconds(10)) {
        auto line = c.read_line(1000);
        REQUIRE(line.ok());
        if (!*line) continue;
        if (client::line_class(**line) == "RECALIBRATE") acked = true;
        auto r = client::parse_rate(**line);
        if (!r || !acked) continue;
        if (r->state != "calibrated") left = true;
        else if (left) back = true;
    }
    CHECK(acked);
    CHECK(left);
    CHECK(back);
    CHECK(test::read_file(dir / "log").find("recalibration requested") != std::string::npos);
}

TEST_CASE("200 connect/disconnect cycles leak no file descriptors", "[system][server]") {
    test::TempDir dir;
    auto p = start(dir, "sim:seed=33");
    { auto c = connect(dir); }
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const int before = count_fds(p->pid());
    for (int i = 0; i < 200; ++i) {
        auto c = client::Connection::connect(dir / "s");
        REQUIRE(c.ok());
        if (i % 2) REQUIRE(c->send(R"({"cmd":"watch"})").ok());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    const int after = count_fds(p->pid());
    INFO("fds before " << before << ", after " << after);
    CHECK(before > 0);
    CHECK(after == before);
}

TEST_CASE("a client that never reads does not delay the others, and bad requests do not either", "[system][server]") {
    test::TempDir dir;
    auto p = start(dir, "sim:seed=34,rate=1000");
    auto stuck = connect(dir);
    REQUIRE(stuck.send(R"({"cmd":"watch"})").ok());  // and never read again
    auto noisy = connect(dir);
    auto reader = connect(dir);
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
            REQUIRE(noisy.send(sent % 4 == 3 ? std::string(5000, 'z') : std::string(bad[sent % 3])).ok());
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
    // machine figure (< 50 ms) is reported by the issue note.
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

TEST_CASE("a garbage state file is set aside and startup proceeds", "[system][state]") {
    test::TempDir dir;
    std::filesystem::create_directories(dir / "state");
    std::ofstream(dir / "state/sim-sim0-s35.state") << "{\"schema\":1,\"trunc";
    auto p = start(dir, "sim:seed=35");
    auto c = connect(dir);
    until_calibrated(c);
    CHECK(std::filesystem::exists(dir / "state/sim-sim0-s35.state.corrupt"));
    CHECK(test::read_file(dir / "log").find("moved aside") != std::string::npos);
}

TEST_CASE("the Python example client watches gyrod", "[system][client]") {
    if (::access("/usr/bin/python3", X_OK) != 0) test::skip("no /usr/bin/python3");
    test::TempDir dir;
    auto p = start(dir, "sim:seed=36");
    { auto c = connect(dir); }
    {
        test::Process py({"/usr/bin/python3", std::string(GYROD_SOURCE_DIR) + "/tools/examples/gyrod_client.py", "--socket",
                          dir / "s", "--count", "5", "--rate", "20"},
                         dir / "py.out");
        for (int i = 0; i < 100 && py.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
        CHECK(py.stop() == 0);
    }
    const std::string out = test::read_file(dir / "py.out");
    INFO(out);
    int n = 0;
    for (size_t pos = 0; (pos = out.find("sim-sim0-s36", pos)) != std::string::npos; ++pos) ++n;
    CHECK(n == 5);
    CHECK(out.find("mrad/s") != std::string::npos);
}

TEST_CASE("format=binary streams fixed little-endian records", "[system][protocol]") {
    test::TempDir dir;
    auto p = start(dir, "sim:seed=37,rate=1000");
    auto c = connect(dir);
    REQUIRE(c.send(R"({"cmd":"watch","format":"binary"})").ok());
    auto ack = c.read_line(2000);
    REQUIRE((ack.ok() && *ack));
    CHECK(nlohmann::json::parse(**ack)["format"] == "binary");
    std::optional<client::Rate> prev;
    int n = 0;
    for (; n < 3000; ++n) {
        auto rec = c.read_bytes(96, 2000);
        REQUIRE((rec.ok() && *rec));
        auto r = client::parse_binary_rate((*rec)->data(), (*rec)->size());
        REQUIRE(r);
        if (prev) {
            REQUIRE(r->seq == prev->seq + 1);
            REQUIRE(r->t_ns == prev->t_ns + 1000000);  // 1 kHz
        }
        CHECK(r->device == "0");
        prev = r;
    }
    CHECK(prev->state == "calibrated");
    CHECK(std::abs(prev->gyro[0]) < 0.2);
    CHECK(prev->bias_sigma[0] > 0);
}

TEST_CASE("the config file is range-checked with file:line, and flags override it", "[system][config]") {
    test::TempDir dir;
    std::ofstream(dir / "ok.conf") << "# gyrod\nsocket = " << (dir / "s") << "\ncalib-window = 2.5\nsource = sim:seed=3\n"
                                   << "source = sim:seed=4\nno-cnn = true\n";
    {
        test::Process p({GYROD_BIN, "--config", dir / "ok.conf", "--calib-window", "3", "--print-config"}, dir / "out");
        for (int i = 0; i < 100 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
        CHECK(p.stop() == 0);
    }
    const std::string out = test::read_file(dir / "out");
    INFO(out);
    CHECK(out.find("\ncalib-window = 3\n") != std::string::npos);
    CHECK(out.find("\nsource = sim:seed=3\nsource = sim:seed=4\n") != std::string::npos);
    CHECK(out.find("\nno-cnn = true\n") != std::string::npos);
    // The printed configuration is itself a config file that reads back the same.
    std::ofstream(dir / "printed.conf") << out;
    {
        test::Process p({GYROD_BIN, "--config", dir / "printed.conf", "--print-config"}, dir / "out2");
        for (int i = 0; i < 100 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
        CHECK(p.stop() == 0);
    }
    CHECK(test::read_file(dir / "out2") == out);
    // --source on the command line replaces the file's list rather than adding to it.
    {
        test::Process p({GYROD_BIN, "--config", dir / "ok.conf", "--source", "sim:seed=9", "--print-config"},
                        dir / "out3");
        for (int i = 0; i < 100 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
        CHECK(p.stop() == 0);
    }
    const std::string out3 = test::read_file(dir / "out3");
    INFO(out3);
    CHECK(out3.find("\nsource = sim:seed=9\n") != std::string::npos);
    CHECK(out3.find("sim:seed=3") == std::string::npos);

    const std::vector<std::pair<std::string, std::string>> bad = {
        {"calib-window = 9000\n", "bad.conf:1: --calib-window: Value 9000 not in range"},
        {"# ok\n\ncolour = red\n", "bad.conf:3:"},
        {"just words\n", "bad.conf:1: expected key = value"},
        {"no-cnn = maybe\n", "bad.conf:1: no-cnn wants true or false"},
    };
    for (const auto& [text, want] : bad) {
        std::ofstream(dir / "bad.conf") << text;
        test::Process p({GYROD_BIN, "--config", dir / "bad.conf"}, dir / "err");
        for (int i = 0; i < 100 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
        CHECK(p.stop() == 1);
        INFO(test::read_file(dir / "err"));
        CHECK(test::read_file(dir / "err").find(want) != std::string::npos);
    }
}

TEST_CASE("several sources are served at once, with device filter, decimation and raw rates", "[system][protocol]") {
    test::TempDir dir;
    std::vector<std::string> argv = {GYROD_BIN, "--socket", dir / "s", "--state-dir", dir / "state",
                                     "--source", "sim:seed=40", "--source", "sim:seed=41,rate=100"};
    test::Process p(argv, dir / "log");
    auto c = connect(dir);
    REQUIRE(c.send(R"({"cmd":"devices"})").ok());
    nlohmann::json devs;
    for (int i = 0; i < 10 && devs.is_null(); ++i) {
        auto line = c.read_line(2000);
        REQUIRE((line.ok() && *line));
        if (client::line_class(**line) == "DEVICES") devs = nlohmann::json::parse(**line);
    }
    REQUIRE(devs["devices"].size() == 2);
    CHECK(devs["devices"][1]["device"] == "sim-sim0-s41");
    CHECK(devs["devices"][1]["rate_hz"] == 100.0);

    REQUIRE(c.send(R"({"cmd":"watch","device":"sim-sim0-s41","rate":10,"raw":true})").ok());
    int n = 0;
    int64_t first = 0, last = 0;
    const auto t0 = Clock::now();
    while (Clock::now() - t0 < std::chrono::seconds(3)) {
        auto line = c.read_line(1000);
        REQUIRE(line.ok());
        if (!*line) continue;
        auto r = client::parse_rate(**line);
        if (!r) continue;
        CHECK(r->device == "sim-sim0-s41");
        REQUIRE(r->has_raw);
        for (int a = 0; a < 3; ++a) CHECK(r->raw[a] - r->bias[a] == Approx(r->gyro[a]).margin(1e-6));
        if (n == 0) first = r->t_ns;
        last = r->t_ns;
        ++n;
    }
    const double hz = (n - 1) / (double(last - first) * 1e-9);
    INFO(n << " decimated lines, " << hz << " Hz");
    CHECK(hz == Approx(10).epsilon(0.05));
}

TEST_CASE("the rt-priority flag gets SCHED_FIFO where permitted, or says why and serves on", "[system][rt]") {
    test::TempDir dir;
    auto p = start(dir, "sim:seed=42", {"--rt-priority", "5"});
    auto c = connect(dir);
    const std::string log = test::read_file(dir / "log");
    INFO(log);
    if (log.find("SCHED_FIFO priority 5") != std::string::npos) {
        CHECK(::sched_getscheduler(p->pid()) == SCHED_FIFO);
    } else {
        CHECK(log.find("SCHED_FIFO not permitted") != std::string::npos);
    }
    REQUIRE(c.send(R"({"cmd":"status"})").ok());
    auto line = c.read_line(3000);
    REQUIRE((line.ok() && *line));
    CHECK(client::line_class(**line) == "STATUS");
}

TEST_CASE("SIGKILL of gyrod at random moments during state writes never leaves a bad state file", "[system][state][crash][slow]") {
    test::TempDir dir;
    Rng rng(91);
    int killed_after_state = 0;
    const std::string state = dir / "state/sim-sim0-s43.state";
    for (int round = 0; round < 200; ++round) {
        // Writes at every 250 ms tick once calibrated (calibration after ~0.35 s).
        test::Process p({GYROD_BIN, "--socket", dir / "s", "--state-dir", dir / "state", "--source",
                         "sim:seed=43,boot=" + std::to_string(round), "--calib-window", "0.1", "--state-write-interval",
                         "0", "--no-cnn", "--config", "/dev/null"},
                        dir / "log");
        std::this_thread::sleep_for(std::chrono::microseconds(int64_t(rng.uniform(300e3, 1500e3))));
        REQUIRE(p.stop(SIGKILL) == 128 + SIGKILL);
        if (!std::filesystem::exists(state)) continue;
        ++killed_after_state;
        const std::string text = test::read_file(state);
        auto parsed = parse_state(text);
        INFO("round " << round << ": " << (parsed.ok() ? "ok" : parsed.error().message));
        REQUIRE(parsed.ok());  // the old or the new state, never a torn one
        CHECK(parsed->device_id == "sim-sim0-s43");
        CHECK_FALSE(std::filesystem::exists(state + ".corrupt"));
    }
    INFO(killed_after_state << " of 200 kills found a state file");
    CHECK(killed_after_state > 150);
    // And the history accumulated across the killed boots.
    auto st = parse_state(test::read_file(state));
    REQUIRE(st.ok());
    CHECK(st->history.size() > 10);
}

TEST_CASE("clients beyond max-clients get an ERROR and are closed, a freed place is reusable", "[system][server]") {
    test::TempDir dir;
    auto p = start(dir, "sim:seed=43", {"--max-clients", "3"});
    std::vector<client::Connection> held;
    for (int i = 0; i < 3; ++i) held.push_back(connect(dir));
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

TEST_CASE("the socket is mode 0660 and owned by --socket-group, an unknown group fails at startup", "[system][server]") {
    test::TempDir dir;
    // A group this process may hand the socket to: its own primary group.
    const group* g = ::getgrgid(::getegid());
    if (!g) test::skip("the test process's group has no name");
    const std::string name = g->gr_name;
    auto p = start(dir, "sim:seed=44", {"--socket-group", name});
    auto c = connect(dir);
    struct stat st{};
    REQUIRE(::stat((dir / "s").c_str(), &st) == 0);
    CHECK((st.st_mode & 0777) == 0660);
    CHECK(st.st_gid == ::getegid());
    CHECK(S_ISSOCK(st.st_mode));

    test::TempDir dir2;
    test::Process bad({GYROD_BIN, "--socket", dir2 / "s", "--state-dir", dir2 / "state", "--source", "sim:",
                       "--socket-group", "no-such-group-gyrod"},
                      dir2 / "log");
    for (int i = 0; i < 200 && bad.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    CHECK(bad.stop() == 1);
    CHECK(test::read_file(dir2 / "log").find("socket group 'no-such-group-gyrod' does not exist") != std::string::npos);
}

TEST_CASE("an unwritable state directory gives a clear error, gyrod serves on, and the state is saved once it is back",
          "[system][state]") {
    test::TempDir dir;
    auto p = start(dir, "sim:seed=45", {"--state-write-interval", "0.5", "--state-retry-interval", "0.3"});
    auto c = connect(dir);
    until_calibrated(c);
    const std::string file = dir / "state/sim-sim0-s45.state";
    for (int i = 0; i < 100 && !std::filesystem::exists(file); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    REQUIRE(std::filesystem::exists(file));
    // The directory goes away and a plain file takes its place: every write fails.
    std::filesystem::remove_all(dir / "state");
    std::ofstream(dir / "state") << "not a directory\n";
    auto status = [&] {
        auto s = connect(dir);
        REQUIRE(s.send(R"({"cmd":"status"})").ok());
        for (int i = 0; i < 10; ++i) {
            auto line = s.read_line(3000);
            REQUIRE(line.ok());
            if (*line && client::line_class(**line) == "STATUS") return nlohmann::json::parse(**line);
        }
        FAIL("no STATUS");
        return nlohmann::json{};
    };
    nlohmann::json j;
    for (int i = 0; i < 60; ++i) {
        j = status();
        if (j["state_write_errors"].get<uint64_t>() >= 3) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    INFO(j.dump());
    CHECK(j["state_write_errors"].get<uint64_t>() >= 3);
    CHECK(j["state_unsaved_devices"] == 1);
    // Rates still flow to the watching client.
    int rates = 0;
    for (int i = 0; i < 400 && rates < 100; ++i) {
        auto line = c.read_line(1000);
        REQUIRE(line.ok());
        if (*line && client::parse_rate(**line)) ++rates;
    }
    CHECK(rates == 100);
    const std::string log = test::read_file(dir / "log");
    CHECK(log.find("state not saved") != std::string::npos);
    CHECK(log.find("still serving, retrying") != std::string::npos);
    // The directory comes back (gyrod recreates it): the newest state lands.
    std::filesystem::remove(dir / "state");
    for (int i = 0; i < 100 && !std::filesystem::exists(file); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    REQUIRE(std::filesystem::exists(file));
    CHECK(parse_state(test::read_file(file)).ok());
    for (int i = 0; i < 50; ++i) {
        j = status();
        if (j["state_unsaved_devices"] == 0) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    CHECK(j["state_unsaved_devices"] == 0);
    CHECK(test::read_file(dir / "log").find("state saved again") != std::string::npos);
}

// gyro-bench asserts nothing about speed (its numbers are for people), but it
// must keep measuring: every case runs and reports a figure.
TEST_CASE("gyro-bench runs every case and reports every figure", "[bench]") {
    test::TempDir dir;
    test::Process bench({std::string(GYROD_TOOLS_DIR) + "/gyro-bench", "--gyrod", GYROD_BIN, "--seconds", "0.5",
                         "--latency-rounds", "2", "--json"},
                        dir / "out");
    for (int i = 0; i < 2400 && bench.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    REQUIRE(bench.stop() == 0);
    const std::string text = test::read_file(dir / "out");
    INFO(text);
    const auto j = nlohmann::json::parse(text, nullptr, false);
    REQUIRE(j.is_object());
    for (const char* who : {"gyrod", "relay"})
        for (const char* p : {"p50", "p99", "p99.9"}) CHECK(j["latency_us"][who][p].get<double>() > 0);
    CHECK(j["p99_ratio"].get<double>() > 0);
    for (const char* f : {"json", "binary"})
        for (const char* n : {"1", "16", "64"}) CHECK(j["samples_per_s"][f].value(n, 0.0) > 0);
    std::vector<std::string> cases = {"200hz_4clients", "1000hz_4clients", "1000hz_fifo20_4clients",
                                      "relay_1000hz_4clients"};
    // The fake IIO device needs root and a private mount namespace; without
    // them gyro-bench says so and skips those cases.
    if (j.contains("skipped")) WARN("gyro-bench skipped: " << j["skipped"].dump());
    if (!j.contains("skipped")) {
        cases.push_back("iio_1000hz_buffer20ms_4clients");
        cases.push_back("iio_1000hz_buffer1ms_4clients");
    }
    for (const auto& k : cases) {
        INFO(k);
        CHECK(j["cpu_pct"].value(k, 0.0) > 0);
        if (k.rfind("relay", 0) != 0) CHECK(j["rss_mib"].value(k, 0.0) > 0);
    }
}
