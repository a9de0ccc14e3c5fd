// System tier, the protocol as clients use it: recalibrate, binary records,
// several devices with filter, decimation and raw rates, the Python example.
#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "support/gyrod_fixture.h"

using namespace gyrod;
using Clock = std::chrono::steady_clock;

TEST_CASE("recalibrate restarts the flow and calibrates again", "[system]") {
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:seed=32");
    auto c = test::connect_gyrod(dir);
    test::watch_until_calibrated(c);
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
        if (r->state != "calibrated")
            left = true;
        else if (left)
            back = true;
    }
    CHECK(acked);
    CHECK(left);
    CHECK(back);
    CHECK(test::read_file(dir / "log").find("recalibration requested") != std::string::npos);
}

TEST_CASE("format=binary streams fixed little-endian records", "[system][protocol]") {
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:seed=37,rate=1000");
    auto c = test::connect_gyrod(dir);
    REQUIRE(c.send(R"({"cmd":"watch","format":"binary"})").ok());
    auto ack = c.read_line(2000);
    REQUIRE((ack.ok() && *ack));
    CHECK(nlohmann::json::parse(**ack)["format"] == "binary");
    std::optional<client::Rate> prev;
    // Replies, DEVICE events and CLOCK lines come between the records as JSON
    // lines: a STATUS asked for mid-stream must leave the records in step.
    std::vector<std::string> lines;
    int n = 0;
    for (; n < 3000; ++n) {
        if (n == 1000) REQUIRE(c.send(R"({"cmd":"status"})").ok());
        const std::string rec = test::next_binary_record(c, 2000, &lines);
        INFO("lines between the records: " << lines.size() << (lines.empty() ? "" : ", the last: " + lines.back()));
        REQUIRE(rec.size() == 96);
        auto r = client::parse_binary_rate(rec.data(), rec.size());
        REQUIRE(r);
        if (prev) {
            REQUIRE(r->seq == prev->seq + 1);
            REQUIRE(r->t_ns == prev->t_ns + 1000000);  // 1 kHz
        }
        CHECK(r->device == "0");
        prev = r;
    }
    CHECK(std::count_if(lines.begin(), lines.end(),
                        [](const std::string& l) { return client::line_class(l) == "STATUS"; }) == 1);
    CHECK(prev->state == "calibrated");
    CHECK(std::abs(prev->gyro[0]) < 0.2);
    CHECK(prev->bias_sigma[0] > 0);
}

TEST_CASE("several sources are served at once, with device filter, decimation and raw rates", "[system][protocol]") {
    test::TempDir dir;
    std::vector<std::string> argv = {GYROD_BIN,  "--socket",    dir / "s",  "--state-dir",         dir / "state",
                                     "--source", "sim:seed=40", "--source", "sim:seed=41,rate=100"};
    test::Process p(argv, dir / "log");
    auto c = test::connect_gyrod(dir);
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

TEST_CASE("the Python example client watches gyrod", "[system][client]") {
    if (::access("/usr/bin/python3", X_OK) != 0) test::skip("no /usr/bin/python3");
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:seed=36");
    { auto c = test::connect_gyrod(dir); }
    {
        test::Process py({"/usr/bin/python3", std::string(GYROD_SOURCE_DIR) + "/tools/examples/gyrod_client.py",
                          "--socket", dir / "s", "--count", "5", "--rate", "20"},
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
