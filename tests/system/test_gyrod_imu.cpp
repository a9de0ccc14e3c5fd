// The whole IMU through the real gyrod and real sockets: accel, temperature,
// gyro_sigma and frame in RATE lines; the binary record's version 2 beside
// version 1; the clock offsets; and gyroctl record replayed through file:.
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include <gyrod/binary_record.h>
#include "model/base/clock.h"
#include "support/gyrod_fixture.h"

using namespace gyrod;
using nlohmann::json;

namespace {
// The next RATE line of a plain watch, as JSON.
json next_rate(client::Connection& c) {
    for (int i = 0; i < 200; ++i) {
        auto line = c.read_line(2000);
        REQUIRE(line.ok());
        if (*line && client::line_class(**line) == "RATE") return json::parse(**line);
    }
    FAIL("no RATE line");
    return {};
}

std::vector<std::vector<std::string>> csv_rows(const std::string& path) {
    std::ifstream in(path);
    std::vector<std::vector<std::string>> rows;
    for (std::string line; std::getline(in, line);) {
        std::vector<std::string> fields;
        std::stringstream ss(line);
        for (std::string f; std::getline(ss, f, ',');) fields.push_back(f);
        rows.push_back(fields);
    }
    return rows;
}
}  // namespace

TEST_CASE("RATE carries accel, temperature, gyro_sigma and frame, and leaves out what a device lacks",
          "[system][imu]") {
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:seed=11,rate=200,frame=imu_link",
                               {"--source", "sim:seed=12,rate=200,accel=0,temp=0,device=bare"});
    auto c = test::connect_gyrod(dir);
    const json devices = json::parse(test::request_reply(c, R"({"cmd":"devices"})", "DEVICES"));
    REQUIRE(devices["devices"].size() == 2);
    std::string full_id;
    for (const auto& d : devices["devices"]) {
        if (d["source"].get<std::string>().find("frame=imu_link") != std::string::npos) {
            full_id = d["device"];
            CHECK(d["frame"] == "imu_link");
        } else {
            CHECK(d["frame"] == d["device"]);  // the default frame is the device id
        }
    }
    REQUIRE(!full_id.empty());
    REQUIRE(c.send(R"({"cmd":"watch"})").ok());
    bool saw_full = false, saw_bare = false;
    for (int i = 0; i < 400 && !(saw_full && saw_bare); ++i) {
        const json r = next_rate(c);
        const bool is_full = r["device"] == full_id;
        if (is_full) {
            saw_full = true;
            REQUIRE(r.contains("accel"));
            const double g =
                std::hypot(r["accel"][0].get<double>(), r["accel"][1].get<double>(), r["accel"][2].get<double>());
            CHECK(g == Approx(9.81).margin(0.5));  // still: gravity, in m/s^2
            REQUIRE(r.contains("temp_c"));
            CHECK(r["temp_c"].get<double>() > -40);
            CHECK(r["temp_c"].get<double>() < 125);
            CHECK(r["frame"] == "imu_link");
        } else {
            saw_bare = true;
            CHECK_FALSE(r.contains("accel"));  // absent, never zero
            CHECK_FALSE(r.contains("temp_c"));
            CHECK(r["frame"] == r["device"]);
        }
        // The measurement sigma: at least the bias sigma, and at least the white noise.
        REQUIRE(r.contains("gyro_sigma"));
        for (int a = 0; a < 3; ++a) CHECK(r["gyro_sigma"][a].get<double>() >= r["bias_sigma"][a].get<double>());
    }
    CHECK(saw_full);
    CHECK(saw_bare);
    // STATUS has the temperature, the noise density and the frame for a metrics scrape.
    const json st = test::status_json(c);
    for (const auto& d : st["devices"]) {
        CHECK(d.contains("noise_density_rad_s_sqrt_hz"));
        CHECK(d.contains("last_calibration_age_s"));
        const bool has_temp = d.contains("temp_c");
        CHECK(has_temp == (d["device"].get<std::string>() == full_id));
    }
    // A frame= that is no frame_id is refused with the reason, at startup.
    test::TempDir bad;
    auto q = test::start_gyrod(bad, "sim:frame=a\"b");
    for (int i = 0; i < 200 && q->running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    CHECK(q->stop() != 0);
    CHECK(test::read_file(bad / "log").find("frame=") != std::string::npos);
}

TEST_CASE("gyro_sigma is honest: the spread of still corrected rates matches it", "[system][imu]") {
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:seed=21,rate=400");
    auto c = test::connect_gyrod(dir);
    test::watch_until_calibrated(c);
    // Still and calibrated: corrected rate = noise + bias error, which gyro_sigma claims to cover.
    std::vector<double> z2;
    double sigma = 0;
    for (int i = 0; i < 2000; ++i) {
        const json r = next_rate(c);
        for (int a = 0; a < 3; ++a) {
            const double s = r["gyro_sigma"][a].get<double>();
            z2.push_back(std::pow(r["gyro"][a].get<double>() / s, 2));
            sigma = s;
        }
    }
    double mean = 0;
    for (double v : z2) mean += v / double(z2.size());
    INFO("mean of (gyro/gyro_sigma)^2 = " << mean << ", gyro_sigma " << sigma);
    CHECK(mean > 0.5);  // not wildly pessimistic
    CHECK(mean < 2.0);  // and not optimistic
}

TEST_CASE("binary version 2 through the SDK, and version 1 unchanged beside it", "[system][imu]") {
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:seed=31,rate=500");
    (void)test::connect_gyrod(dir);
    auto v2 = client::Client::connect(dir / "s");
    REQUIRE(v2.ok());
    client::WatchOptions w;
    w.binary = true;
    w.binary_version = 2;
    REQUIRE(v2->watch(w).ok());
    // Old clients: a watch without a version gets today's 96-byte records.
    auto v1 = test::connect_gyrod(dir);
    REQUIRE(v1.send(R"({"cmd":"watch","format":"binary"})").ok());
    auto ack = v1.read_line(2000);
    REQUIRE((ack.ok() && *ack));
    for (int i = 0; i < 200; ++i) {
        const std::string rec = test::next_binary_record(v1, 2000);
        REQUIRE(wire::binary_record_size(rec.data(), rec.size()) == wire::kBinaryRecordBytes);
    }
    int n = 0;
    for (int i = 0; i < 2000 && n < 500; ++i) {
        auto item = v2->next(2000);
        REQUIRE(item.ok());
        REQUIRE(*item);
        auto* r = std::get_if<client::Rate>(&**item);
        if (!r) continue;
        ++n;
        CHECK(r->has_accel);
        CHECK(r->has_temp);
        CHECK(r->has_gyro_sigma);
        CHECK(r->has_raw);
        CHECK(std::hypot(r->accel[0], r->accel[1], r->accel[2]) == Approx(9.81).margin(0.5));
        CHECK(r->gyro_sigma[0] >= float(r->bias_sigma[0]));
        CHECK(r->raw[0] - r->bias[0] == Approx(r->gyro[0]).margin(1e-12));
    }
    CHECK(n == 500);
}

TEST_CASE("the clock offsets put records on CLOCK_REALTIME and CLOCK_BOOTTIME", "[system][clock]") {
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:seed=41,rate=200");
    (void)test::connect_gyrod(dir);
    auto c = client::Client::connect(dir / "s");
    REQUIRE(c.ok());
    REQUIRE(c->watch().ok());
    REQUIRE(c->clock().known);
    for (int i = 0; i < 50; ++i) {
        auto item = c->next(2000);
        REQUIRE((item.ok() && *item));
        auto* r = std::get_if<client::Rate>(&**item);
        if (!r) continue;
        // A record is at most a moment old: its realtime stamp is that close to our wall clock now.
        const int64_t now_real = clock_ns(CLOCK_REALTIME), now_boot = clock_ns(CLOCK_BOOTTIME);
        CHECK(r->realtime_ns <= now_real + 2'000'000);
        CHECK(now_real - r->realtime_ns < 1'000'000'000);
        CHECK(now_boot - r->boottime_ns < 1'000'000'000);
        CHECK(r->boottime_ns <= now_boot + 2'000'000);
    }
}

TEST_CASE("a wall-clock step under the running gyrod sends a CLOCK line with the new offset", "[system][clock]") {
    // The step is injected into gyrod alone by libfaketime (its realtime
    // clock reads an offset from a file we change), never the machine's clock.
    std::string faketime;
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator("/usr/lib", ec))
        if (std::filesystem::exists(e.path() / "faketime/libfaketimeMT.so.1"))
            faketime = e.path() / "faketime/libfaketimeMT.so.1";
    if (faketime.empty()) test::skip("no /usr/lib/*/faketime/libfaketimeMT.so.1 (libfaketime; tools/deps installs it)");
    test::TempDir dir;
    { std::ofstream(dir / "offset") << "+0\n"; }
    test::Process p(
        test::preloaded(faketime, {"FAKETIME_TIMESTAMP_FILE=" + dir / "offset", "FAKETIME_NO_CACHE=1",
                                   "FAKETIME_DONT_FAKE_MONOTONIC=1", test::gyrod_bin(), "--socket", dir / "s",
                                   "--state-dir", dir / "state", "--source", "sim:seed=61,rate=200"}),
        dir / "log");
    auto c = test::connect_gyrod(dir);
    const json watch = json::parse(test::request_reply(c, R"({"cmd":"watch"})", "WATCH"));
    const int64_t before = watch["clock"]["realtime_offset_ns"].get<int64_t>();
    CHECK(std::llabs(before - (clock_ns(CLOCK_REALTIME) - clock_ns(CLOCK_MONOTONIC))) < 100'000'000);
    {
        std::ofstream(dir / "offset") << "+3600s\n";  // an RTC set an hour late, read after boot
    }
    std::optional<json> clock_line;
    uint64_t rates_after = 0;
    for (int i = 0; i < 2000 && !clock_line; ++i) {
        auto line = c.read_line(2000);
        REQUIRE(line.ok());
        if (!*line) continue;
        if (client::line_class(**line) == "CLOCK") clock_line = json::parse(**line);
        if (client::line_class(**line) == "RATE") ++rates_after;
    }
    INFO(test::read_file(dir / "log"));
    REQUIRE(clock_line);
    const int64_t after = (*clock_line)["clock"]["realtime_offset_ns"].get<int64_t>();
    CHECK(std::llabs(after - before - 3600'000'000'000LL) < 100'000'000);
    // The records go on, on the same monotonic clock: only the offset moved.
    const json r = next_rate(c);
    CHECK(r["t_ns"].get<int64_t>() > watch["clock"]["measured_t_ns"].get<int64_t>());
    CHECK(rates_after < 1000);  // told within the few ticks it takes (50 rates a tick), not 5 s later
}

TEST_CASE("gyroctl record, replayed through file:, gives the same samples to the last digit", "[system][record]") {
    test::TempDir dir;
    const std::string gyroctl = std::string(GYROD_TOOLS_DIR) + "/gyroctl";
    {
        auto p = test::start_gyrod(dir, "sim:seed=51,rate=200,accel=1,temp=1,mount=0:1:0;-1:0:0;0:0:1");
        (void)test::connect_gyrod(dir);
        REQUIRE(test::run_tool({gyroctl, "--socket", dir / "s", "record", "--seconds", "3", "-o", dir / "rec.csv"},
                               dir / "rec.log") == 0);
    }
    const auto first = csv_rows(dir / "rec.csv");
    INFO(test::read_file(dir / "rec.log"));
    REQUIRE(first.size() > 400);  // 3 s at 200 Hz, and the header
    CHECK(first[0].size() == 8);  // t_ns, gyro, accel, temp
    // The replay, recorded the same way. The recording is put in place once
    // the recorder listens, so that it sees the replay from its first row.
    test::TempDir again;
    {
        auto p = test::start_gyrod(again, "file:" + again / "replay.csv");
        (void)test::connect_gyrod(again);
        test::Process rec({gyroctl, "--socket", again / "s", "record", "--seconds", "8", "-o", again / "rec.csv"},
                          again / "rec.log");
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
        std::filesystem::copy_file(dir / "rec.csv", again / "replay.tmp");
        std::filesystem::rename(again / "replay.tmp", again / "replay.csv");
        for (int i = 0; i < 300 && rec.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
        CHECK(rec.stop() == 0);
    }
    const auto second = csv_rows(again / "rec.csv");
    INFO(test::read_file(again / "rec.log"));
    REQUIRE(second.size() == first.size());
    CHECK(second[0] == first[0]);
    const long long t0a = std::stoll(first[1][0]), t0b = std::stoll(second[1][0]);
    for (size_t i = 1; i < first.size(); ++i) {
        INFO("row " << i);
        REQUIRE(first[i].size() == second[i].size());
        // Device time keeps its steps exactly; the replay runs on today's monotonic clock.
        CHECK(std::stoll(second[i][0]) - t0b == std::stoll(first[i][0]) - t0a);
        for (size_t k = 1; k < first[i].size(); ++k) REQUIRE(second[i][k] == first[i][k]);
    }
}
