// System tier: the real gyrod reading fake IIO devices through the real libiio
// local backend. tools/gyro-fake-iio builds the device in a private mount
// namespace (root only; otherwise these tests report SKIPPED) and runs gyrod
// inside it.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <nlohmann/json.hpp>

#include "daemon/state_store.h"
#include "drivers/sim_source.h"
#include "model/base/clock.h"
#include "support/test_support.h"

using namespace gyrod;
using Clock = std::chrono::steady_clock;

namespace {

struct FakeIioGyrod {
    test::TempDir dir;
    std::string control = dir / "control";
    std::string socket = dir / "s";
    std::unique_ptr<test::Process> proc;

    FakeIioGyrod(const std::vector<std::string>& fake_args,
                 const std::string& source = "iio:", const std::vector<std::string>& gyrod_args = {}) {
        if (::geteuid() != 0) test::skip("fake IIO devices need root (a private mount namespace for the sysfs tree)");
        REQUIRE(::mkfifo(control.c_str(), 0600) == 0);
        std::vector<std::string> argv = {std::string(GYROD_TOOLS_DIR) + "/gyro-fake-iio", "--control", control};
        argv.insert(argv.end(), fake_args.begin(), fake_args.end());
        for (const std::string& a :
             {std::string("--"), std::string(GYROD_BIN), std::string("--source"), source, std::string("--socket"),
              socket, std::string("--state-dir"), dir / "state", std::string("--config"), std::string("/dev/null")})
            argv.push_back(a);
        argv.insert(argv.end(), gyrod_args.begin(), gyrod_args.end());
        proc = std::make_unique<test::Process>(argv, dir / "log");
    }
    std::string log() const { return test::read_file(dir / "log"); }
    void send_control(const std::string& cmd) {
        const int fd = ::open(control.c_str(), O_WRONLY | O_NONBLOCK);
        REQUIRE(fd >= 0);
        const std::string line = cmd + "\n";
        REQUIRE(::write(fd, line.data(), line.size()) == ssize_t(line.size()));
        ::close(fd);
    }
    client::Connection connect() {
        for (int i = 0; i < 200; ++i) {
            if (!proc->running()) break;
            auto c = client::Connection::connect(socket);
            if (c.ok()) {
                auto v = c->read_line(3000);
                REQUIRE((v.ok() && *v));
                return std::move(*c);
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
        }
        const int code = proc->stop();
        INFO(log());
        if (code == 77) test::skip("gyro-fake-iio could not make a private mount namespace: " + log());
        FAIL("gyrod on the fake IIO device did not come up (exit " << code << ")");
        return std::move(*client::Connection::connect(socket));
    }
};

// The simulator's turn-on bias for `uri` (bi=0, rrw=0: constant all boot).
Vec3 truth_bias(const std::string& sim_uri) {
    auto parsed = SourceUri::parse(sim_uri);
    REQUIRE(parsed.ok());
    auto cfg = sim_config_from_uri(*parsed, nullptr);
    REQUIRE(cfg.ok());
    GyroSimulator sim(*cfg);
    ImuSample s;
    SimTruth t;
    sim.next(s, t);
    return t.bias_rad_s;
}

// Watches until calibrated, then collects `n` more RATE lines.
std::vector<client::Rate> calibrated_rates(client::Connection& c, size_t n) {
    REQUIRE(c.send(R"({"cmd":"watch"})").ok());
    std::vector<client::Rate> out;
    const auto t0 = Clock::now();
    // 60 s at most, left as soon as they came: the emulated board once took more than 20.
    while (out.size() < n && Clock::now() - t0 < std::chrono::seconds(60)) {
        auto line = c.read_line(1000);
        REQUIRE(line.ok());
        if (!*line) continue;
        auto r = client::parse_rate(**line);
        if (r && (r->state == "calibrated" || !out.empty())) out.push_back(*r);
    }
    REQUIRE(out.size() == n);
    return out;
}

void check_against_truth(client::Connection& c, const std::vector<client::Rate>& rates, const Vec3& truth,
                         double quant_rad_s) {
    Vec3 mean = Vec3::Zero();
    for (const auto& r : rates) mean += Vec3(r.gyro[0], r.gyro[1], r.gyro[2]);
    mean /= double(rates.size());
    const client::Rate& last = rates.back();
    for (int a = 0; a < 3; ++a) {
        INFO("axis " << a << ": served bias " << last.bias[a] << ", truth " << truth[a] << ", sigma "
                     << last.bias_sigma[a] << "; mean corrected rate " << mean[a]);
        CHECK(std::abs(last.bias[a] - truth[a]) < 4 * last.bias_sigma[a] + quant_rad_s);
        // Still platform: the corrected rate averages to zero (noise 14 mrad/s per sample).
        CHECK(std::abs(mean[a]) < 0.006 + quant_rad_s);
    }
    uint64_t missing = 0;
    for (size_t i = 1; i < rates.size(); ++i) {
        REQUIRE(rates[i].seq > rates[i - 1].seq);
        missing += rates[i].seq - rates[i - 1].seq - 1;
    }
    if (missing == 0) return;
    // A record may go missing only where gyrod counted it: dropped for a
    // client that fell behind (a starved test process on a loaded machine),
    // or a gap in the device's own sequence. Never silently.
    REQUIRE(c.send(R"({"cmd":"status"})").ok());
    for (int i = 0; i < 5000; ++i) {
        auto line = c.read_line(2000);
        REQUIRE((line.ok() && *line));
        if (client::line_class(**line) != "STATUS") continue;
        const auto st = nlohmann::json::parse(**line);
        const auto drops = st["drops"].get<uint64_t>(), gaps = st["devices"][0]["gaps"].get<uint64_t>();
        WARN(missing << " RATE record(s) missing from the " << rates.size() << " read; gyrod counted " << drops
                     << " dropped for slow clients and " << gaps << " gaps in the device's sequence");
        CHECK(missing <= drops + gaps);
        return;
    }
    FAIL("no STATUS");
}

}  // namespace

TEST_CASE("IIO: rates served from fake devices match the simulator's truth for every scan layout",
          "[system][iio][threads]") {
    struct Layout {
        const char* type;
        double scale;
    };
    const Layout layouts[] = {
        {"le:s16/16>>0", 0.000266316}, {"be:s16/16>>0", 0.000266316},   {"le:s32/32>>0", 1e-6},
        {"le:s12/16>>4", 0.0005},      {"le:s16/16X2>>0", 0.000266316}, {"be:u16/16>>0", 0.000266316},
    };
    int seed = 60;
    for (const Layout& l : layouts) {
        DYNAMIC_SECTION(l.type) {
            // An unsigned layout needs an offset so that negative rates fit (as real ADCs do).
            const bool is_unsigned = std::string(l.type).find(":u") != std::string::npos;
            const std::string sim = "sim:seed=" + std::to_string(seed) + ",rate=200,bi=0,rrw=0";
            char scale[32];
            std::snprintf(scale, sizeof scale, "%.9g", l.scale);
            std::vector<std::string> args = {"--sim", sim, "--type", l.type, "--scale", scale, "--temp"};
            if (is_unsigned) args.insert(args.end(), {"--offset", "-32768"});
            FakeIioGyrod g(args);
            auto c = g.connect();
            const auto rates = calibrated_rates(c, 200);
            INFO(g.log());
            check_against_truth(c, rates, truth_bias(sim), l.scale);
            // The device's own timestamps, on CLOCK_MONOTONIC: recent, 5 ms apart.
            CHECK(std::abs(double(monotonic_ns() - rates.back().t_ns)) < 1e9);
            CHECK(rates.back().t_ns - rates[rates.size() - 2].t_ns == 5'000'000);
            // The whole IMU of the scan: accel in the body frame (a still platform
            // feels 1 g), the temperature channel, and the measurement sigma.
            for (const auto& r : rates) {
                REQUIRE(r.has_accel);
                REQUIRE(r.has_temp);
                REQUIRE(r.has_gyro_sigma);
            }
            const auto& last = rates.back();
            CHECK(std::hypot(last.accel[0], last.accel[1], last.accel[2]) == Approx(9.81).margin(0.3));
            CHECK(last.temp_c > -40);
            CHECK(last.temp_c < 125);
            for (int a = 0; a < 3; ++a) CHECK(last.gyro_sigma[a] >= last.bias_sigma[a]);
            REQUIRE(c.send(R"({"cmd":"status"})").ok());
            for (int i = 0; i < 500; ++i) {
                auto line = c.read_line(2000);
                REQUIRE((line.ok() && *line));
                if (client::line_class(**line) != "STATUS") continue;
                const auto j = nlohmann::json::parse(**line);
                const auto& d = j["devices"][0];
                CHECK(d["device"] == "iio-fake-gyro");
                CHECK(d["rate_hz"] == 200.0);
                CHECK(d["source_health"]["overruns"] == 0);
                CHECK(d["source_health"]["connected"] == true);
                break;
            }
        }
        ++seed;
    }
}

TEST_CASE("IIO: per-axis scale, the driver's mount matrix, a mount= override and a realtime clock are applied",
          "[system][iio][threads]") {
    const std::string mount = "0, 1, 0; -1, 0, 0; 0, 0, 1";
    SECTION("mount_matrix attribute, per-axis scale, timestamps on CLOCK_REALTIME") {
        const std::string sim = "sim:seed=70,rate=200,bi=0,rrw=0";
        FakeIioGyrod g({"--sim", sim, "--per-axis-scale", "--scale", "0.0005", "--mount", mount, "--mount-attr",
                        "mount_matrix", "--fixed-clock"});
        auto c = g.connect();
        const auto rates = calibrated_rates(c, 200);
        INFO(g.log());
        check_against_truth(c, rates, truth_bias(sim), 0.0005);
        // Realtime device stamps were mapped onto CLOCK_MONOTONIC.
        CHECK(std::abs(double(monotonic_ns() - rates.back().t_ns)) < 1e9);
    }
    SECTION("no mount attribute, mount= in the source URI") {
        const std::string sim = "sim:seed=71,rate=200,bi=0,rrw=0";
        FakeIioGyrod g({"--sim", sim, "--mount", mount, "--mount-attr", ""}, "iio:fake-gyro,mount=0:1:0;-1:0:0;0:0:1");
        auto c = g.connect();
        const auto rates = calibrated_rates(c, 200);
        INFO(g.log());
        check_against_truth(c, rates, truth_bias(sim), 0.000266316);
    }
}

TEST_CASE("IIO: a 3 s stall and a remove-and-return keep every client connected, no-data, then data, bias kept",
          "[system][iio][faults][threads]") {
    const std::string sim = "sim:seed=72,rate=200,bi=0,rrw=0";
    FakeIioGyrod g({"--sim", sim});
    auto a = g.connect();
    auto b = g.connect();
    const auto before = calibrated_rates(a, 50);
    REQUIRE(b.send(R"({"cmd":"watch","rate":10})").ok());

    // Reads both clients until each has seen DEVICE no-data and then RATE lines again.
    auto outage = [&](const std::string& start, const std::string& end, double hold_s) {
        g.send_control(start);
        std::this_thread::sleep_for(std::chrono::duration<double>(hold_s));
        if (!end.empty()) g.send_control(end);
        for (client::Connection* c : {&a, &b}) {
            bool no_data = false, back = false;
            int rates_after = 0;
            const auto t0 = Clock::now();
            while (rates_after < 5 && Clock::now() - t0 < std::chrono::seconds(20)) {
                auto line = c->read_line(1000);
                REQUIRE(line.ok());  // never disconnected
                if (!*line) continue;
                const std::string cls = client::line_class(**line);
                if (cls == "DEVICE") {
                    const auto j = nlohmann::json::parse(**line);
                    if (j["state"] == "no-data")
                        no_data = true;
                    else if (no_data)
                        back = true;
                }
                if (cls == "RATE" && back) ++rates_after;
            }
            INFO(start << ": " << g.log());
            CHECK(no_data);
            CHECK(back);
            CHECK(rates_after == 5);
        }
    };
    outage("stall", "resume", 3.0);
    outage("remove", "restore", 2.0);

    const auto after = calibrated_rates(a, 50);
    const Vec3 truth = truth_bias(sim);
    for (int i = 0; i < 3; ++i) {
        INFO("axis " << i << " before " << before.back().bias[i] << " after " << after.back().bias[i] << " truth "
                     << truth[i]);
        CHECK(std::abs(after.back().bias[i] - truth[i]) < 4 * after.back().bias_sigma[i] + 3e-4);
    }
    // The log is written by another process: on a slow (emulated) board give
    // it time, and show it whole if a line never comes.
    const std::vector<std::string> expected = {"device removed", "device is back", "device reopened; recalibrating"};
    std::string log = g.log();
    auto has_all = [&] {
        for (const std::string& e : expected)
            if (log.find(e) == std::string::npos) return false;
        return true;
    };
    for (auto t0 = Clock::now(); !has_all() && Clock::now() - t0 < std::chrono::seconds(10); log = g.log())
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    INFO("gyro-fake-iio and gyrod log (" << log.size() << " bytes):\n" << log);
    CHECK(has_all());
    CHECK(std::filesystem::exists(g.dir / "state/iio-fake-gyro.state"));
}

TEST_CASE("IIO: a device that comes back without its buffer is not polled in its place, and is used again once whole",
          "[system][iio][faults][threads]") {
    FakeIioGyrod g({"--sim", "sim:seed=74,rate=200,bi=0,rrw=0"});
    auto c = g.connect();
    calibrated_rates(c, 10);
    g.send_control("remove");
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    g.send_control("restore-unbuffered");
    // For 2 s the device is there but half-formed: no RATE may be served from it.
    int rates_while_half = 0;
    bool no_data = false;
    for (auto t0 = Clock::now(); Clock::now() - t0 < std::chrono::seconds(2);) {
        auto line = c.read_line(200);
        REQUIRE(line.ok());
        if (!*line) continue;
        if (client::line_class(**line) == "DEVICE" && nlohmann::json::parse(**line)["state"] == "no-data")
            no_data = true;
        else if (no_data && client::line_class(**line) == "RATE")
            ++rates_while_half;
    }
    INFO(g.log());
    CHECK(no_data);
    CHECK(rates_while_half == 0);
    CHECK(g.log().find("is back without its buffer") != std::string::npos);
    // Whole again: served again, with the bias it had.
    g.send_control("remove");
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    g.send_control("restore");
    int rates_after = 0;
    for (auto t0 = Clock::now(); rates_after < 20 && Clock::now() - t0 < std::chrono::seconds(20);) {
        auto line = c.read_line(1000);
        REQUIRE(line.ok());
        if (*line && client::line_class(**line) == "RATE") ++rates_after;
    }
    CHECK(rates_after == 20);
    CHECK(g.log().find("polling _raw") == std::string::npos);
}

namespace {
nlohmann::json device_status(client::Connection& c) {
    REQUIRE(c.send(R"({"cmd":"status"})").ok());
    for (int i = 0; i < 5000; ++i) {
        auto line = c.read_line(2000);
        REQUIRE((line.ok() && *line));
        if (client::line_class(**line) == "STATUS") return nlohmann::json::parse(**line)["devices"][0];
    }
    FAIL("no STATUS");
    return {};
}

// Reads RATE lines for about `seconds`, returning how many came; counts
// those that said the platform was moving.
// RATE lines for `seconds`; `moving` and `with_accel` count those moving and those carrying accel.
int rates_for(client::Connection& c, double seconds, int* moving = nullptr, int* with_accel = nullptr) {
    int n = 0;
    for (auto t0 = Clock::now(); Clock::now() - t0 < std::chrono::duration<double>(seconds);) {
        auto line = c.read_line(200);
        REQUIRE(line.ok());
        if (!*line) continue;
        auto r = client::parse_rate(**line);
        if (!r) continue;
        ++n;
        if (moving && r->state == "moving") ++*moving;
        if (with_accel && r->has_accel) ++*with_accel;
    }
    return n;
}

// gyrod serves on with the device listed no-data, `reason` in its source
// health and in the log.
void expect_no_data_with(FakeIioGyrod& g, const std::string& reason) {
    auto c = g.connect();
    nlohmann::json d;
    for (int i = 0; i < 50; ++i) {
        d = device_status(c);
        if (d["source_health"]["last_error"].get<std::string>().find(reason) != std::string::npos) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    INFO(d.dump() << "\n" << g.log());
    CHECK(d["state"] == "no-data");
    CHECK(d["source_health"]["connected"] == false);
    CHECK(d["source_health"]["last_error"].get<std::string>().find(reason) != std::string::npos);
    CHECK(g.log().find(reason) != std::string::npos);
    CHECK(g.proc->running());
}

}  // namespace

TEST_CASE("IIO: accel= reads a separate accel device beside the gyro, and gyro rates flow on when it stops",
          "[system][iio][accel][threads]") {
    const std::string sim = "sim:seed=75,rate=200,bi=0,rrw=0";
    FakeIioGyrod g({"--sim", sim, "--accel-device", "fake-accel", "--mount", "0, 1, 0; -1, 0, 0; 0, 0, 1"},
                   "iio:fake-gyro,accel=fake-accel");
    auto c = g.connect();
    const auto rates = calibrated_rates(c, 200);
    INFO(g.log());
    check_against_truth(c, rates, truth_bias(sim), 0.000266316);
    CHECK(g.log().find("accel from fake-accel at 200 Hz") != std::string::npos);
    // Served with the gyro while current: the other device's reading, at most one accel period old.
    int served_accel = 0;
    for (const auto& r : rates) served_accel += r.has_accel ? 1 : 0;
    CHECK(served_accel > 150);
    // The newest that carries it: on a loaded machine the accel device may
    // lag the gyro by more than a period, and that sample is served without.
    const auto with_accel = std::find_if(rates.rbegin(), rates.rend(), [](const auto& r) { return r.has_accel; });
    REQUIRE(with_accel != rates.rend());
    CHECK(std::hypot(with_accel->accel[0], with_accel->accel[1], with_accel->accel[2]) == Approx(9.81).margin(0.3));
    auto d = device_status(c);
    INFO(d.dump());
    // Scale and decoding of the other device: a still platform feels 1 g.
    CHECK(std::abs(d["source_health"]["accel_norm_m_s2"].get<double>() - 9.81) < 0.2);
    const double carried = d["source_health"]["accel_samples"].get<double>();
    CHECK(carried > 200);
    CHECK(d["source_health"]["accel_stale"] == 0.0);

    // The platform stays still throughout: losing and regaining accel is not motion.
    int moving = 0, accel_while_stalled = 0, accel_after = 0;
    g.send_control("stall-accel");
    CHECK(rates_for(c, 0.3) > 0);                                   // the stall reaches gyrod
    CHECK(rates_for(c, 2.2, &moving, &accel_while_stalled) > 350);  // 200 Hz gyro, undisturbed
    CHECK(accel_while_stalled == 0);  // no reading is current: absent, never a stale one as new
    d = device_status(c);
    CHECK(d["source_health"]["accel_stale"] == 1.0);
    CHECK(g.log().find("no data from accel device fake-accel; gyro rates go on without accel") != std::string::npos);
    const double carried_stalled = d["source_health"]["accel_samples"].get<double>();

    g.send_control("resume-accel");
    CHECK(rates_for(c, 3.0, &moving, &accel_after) > 500);
    CHECK(accel_after > 300);
    CHECK(moving == 0);
    d = device_status(c);
    CHECK(d["source_health"]["accel_stale"] == 0.0);
    CHECK(d["source_health"]["accel_samples"].get<double>() > carried_stalled + 100);
    CHECK(g.log().find("accel data from fake-accel again") != std::string::npos);
}

TEST_CASE(
    "IIO: accel readings that reach gyrod 40 ms late, held across gyro samples, do not make a still platform moving",
    "[system][iio][accel][threads]") {
    const std::string sim = "sim:seed=78,rate=200,bi=0,rrw=0";
    FakeIioGyrod g({"--sim", sim, "--accel-device", "fake-accel", "--accel-delay-ms", "40"},
                   "iio:fake-gyro,accel=fake-accel");
    auto c = g.connect();
    const auto rates = calibrated_rates(c, 100);
    check_against_truth(c, rates, truth_bias(sim), 0.000266316);
    int moving = 0;
    CHECK(rates_for(c, 6.0, &moving) > 1000);
    const auto d = device_status(c);
    INFO(d.dump() << "\n" << g.log());
    CHECK(d["source_health"]["accel_samples"].get<double>() > 1000);  // accel was attached, late
    CHECK(d["source_health"]["accel_stale"] == 0.0);
    CHECK(moving == 0);
}

TEST_CASE("IIO: accel= naming no device lists the device as no-data with the devices found, and gyrod serves on",
          "[system][iio][accel][threads]") {
    FakeIioGyrod g({}, "iio:fake-gyro,accel=bmi999-accel");
    expect_no_data_with(g, "accel=bmi999-accel: no such device; found iio:device0 (fake-gyro");
}

TEST_CASE("IIO: rate= takes the nearest rate the device offers, and says so", "[system][iio][threads]") {
    FakeIioGyrod g({"--sim", "sim:seed=76,rate=200", "--rates-available", "50 100 200 400"}, "iio:fake-gyro,rate=250");
    auto c = g.connect();
    // The reader thread connects by itself: wait until it has.
    auto d = device_status(c);
    for (int i = 0; i < 100 && d["rate_hz"] == 0.0; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        d = device_status(c);
    }
    INFO(g.log());
    CHECK(d["rate_hz"] == 200.0);
    CHECK(g.log().find("rate=250 Hz is not offered (sampling_frequency_available: 50 100 200 400); using the nearest, "
                       "200 Hz") != std::string::npos);
}

TEST_CASE("IIO: garbage in in_anglvel_scale is a no-data reason naming the file, not a crash",
          "[system][iio][threads]") {
    FakeIioGyrod g({"--scale-text", "0.00026x garbage"});
    expect_no_data_with(g, "in_anglvel_scale: cannot parse '0.00026x garbage' as a number");
}

TEST_CASE("IIO: a wrong device name is a no-data reason listing what was found, a device without a buffer is polled",
          "[system][iio][threads]") {
    {
        FakeIioGyrod g({}, "iio:bmi999");
        expect_no_data_with(g, "no device named 'bmi999'");
        CHECK(g.log().find("found iio:device0 (fake-gyro, anglvel)") != std::string::npos);
    }
    {
        const std::string sim = "sim:seed=73,rate=200,bi=0,rrw=0";
        FakeIioGyrod g({"--sim", sim, "--no-buffer"}, "iio:fake-gyro,poll_hz=50");
        auto c = g.connect();
        REQUIRE(c.send(R"({"cmd":"watch"})").ok());
        int rates = 0;
        for (int i = 0; i < 400 && rates < 20; ++i) {
            auto line = c.read_line(1000);
            REQUIRE(line.ok());
            if (*line && client::parse_rate(**line)) ++rates;
        }
        CHECK(rates == 20);
        CHECK(g.log().find("no buffer support; polling _raw attributes at 50 Hz") != std::string::npos);
    }
    {  // trigger= attaches the named trigger; an unknown one is a clear error
        FakeIioGyrod g({"--trigger", "fake-gyro-dev0"}, "iio:fake-gyro,trigger=fake-gyro-dev0");
        auto c = g.connect();
        REQUIRE(c.send(R"({"cmd":"watch"})").ok());
        bool rate = false;
        for (int i = 0; i < 100 && !rate; ++i) {
            auto line = c.read_line(1000);
            REQUIRE(line.ok());
            rate = *line && client::parse_rate(**line);
        }
        CHECK(rate);
        FakeIioGyrod bad({"--trigger", "fake-gyro-dev0"}, "iio:fake-gyro,trigger=nope");
        expect_no_data_with(bad, "no trigger named 'nope'");
    }
}

TEST_CASE("IIO: a gyro absent at start is listed no-data, found when it appears, and calibrates",
          "[system][iio][threads]") {
    FakeIioGyrod g({"--absent", "--sim", "sim:seed=79,rate=200,bi=0,rrw=0"}, "iio:fake-gyro");
    expect_no_data_with(g, "no device named 'fake-gyro'");
    g.send_control("restore");
    auto c = g.connect();
    const auto rates = calibrated_rates(c, 200);
    check_against_truth(c, rates, truth_bias("sim:seed=79,rate=200,bi=0,rrw=0"), 0.000266316);
    CHECK(g.log().find("connected to fake-gyro at 200 Hz") != std::string::npos);
}

TEST_CASE("IIO: a gyro that appears 20 s after start serves within 2 s, whatever the backoff reached",
          "[system][iio][threads]") {
    // Before: the backoff (1, 2, 4, 8, 16, 30 s) found it up to 11 s late here.
    // A machine too slow or too loaded (an emulated board) to start gyrod
    // at once is given that much more: the time it took to come up.
    const auto started = std::chrono::steady_clock::now();
    FakeIioGyrod g({"--absent", "--sim", "sim:seed=81,rate=200"}, "iio:fake-gyro");
    auto c = g.connect();
    const double startup_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    REQUIRE(c.send(R"({"cmd":"watch"})").ok());
    std::this_thread::sleep_for(std::chrono::seconds(20));
    g.send_control("restore");
    const auto appeared = std::chrono::steady_clock::now();
    std::optional<client::Rate> first;
    while (!first && std::chrono::steady_clock::now() - appeared < std::chrono::seconds(60)) {
        auto line = c.read_line(100);
        REQUIRE(line.ok());
        if (*line) first = client::parse_rate(**line);
    }
    const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - appeared).count();
    INFO(g.log());
    REQUIRE(first);
    INFO("gyrod came up in " << startup_s << " s");
    CHECK(took_s < 2.0 + startup_s);
    WARN("an IIO gyro appearing 20 s after start served in " << took_s << " s (gyrod came up in " << startup_s
                                                             << " s)");
}

TEST_CASE("IIO: a device is named by its label, else its name and parent bus address, and an old state file follows it",
          "[system][iio][threads]") {
    {
        FakeIioGyrod g({"--label", "imu-left"}, "iio:imu-left");
        auto c = g.connect();
        const auto rates = calibrated_rates(c, 10);
        CHECK(rates.back().device == "iio-imu-left");
    }
    // State kept under the id an earlier gyrod used (the name alone) moves to the new one.
    test::TempDir state;
    DeviceState old;
    old.device_id = "iio-fake-gyro";
    old.bias_rad_s = Vec3(0.011, -0.022, 0.033);
    old.sigma_rad_s = Vec3::Constant(2e-4);
    old.history.push_back({old.bias_rad_s, old.sigma_rad_s, 0, false, 1.7e9, 3});
    REQUIRE(StateStore(state.path()).save(old).ok());
    FakeIioGyrod g({"--parent", "1-0068", "--sim", "sim:seed=80,rate=200"}, "iio:fake-gyro",
                   {"--state-dir", state.path()});  // the last --state-dir wins
    auto c = g.connect();
    REQUIRE(c.send(R"({"cmd":"watch"})").ok());
    std::optional<client::Rate> first;
    for (int i = 0; i < 200 && !first; ++i) {
        auto line = c.read_line(1000);
        REQUIRE(line.ok());
        if (*line) first = client::parse_rate(**line);
    }
    REQUIRE(first);
    INFO(g.log());
    CHECK(first->device == "iio-fake-gyro-1-0068");
    CHECK(first->bias[1] == Approx(-0.022).margin(1e-9));  // the prior, served from the first sample
    CHECK(g.log().find("migrated the state of iio-fake-gyro") != std::string::npos);
    CHECK(std::filesystem::exists(state / "iio-fake-gyro-1-0068.state"));
    CHECK(std::filesystem::exists(state / "iio-fake-gyro.state.migrated"));
}
