// System tier: the real gyrod binary on sim:, over its real Unix socket.
#include <catch2/catch.hpp>
#include <chrono>
#include <nlohmann/json.hpp>

#include "drivers/sim_source.h"
#include "support/test_support.h"

using namespace gyrod;
using Clock = std::chrono::steady_clock;

namespace {
struct Gyrod {
    test::TempDir dir;
    std::string socket = dir / "gyrod.sock";
    std::unique_ptr<test::Process> proc;
    explicit Gyrod(const std::vector<std::string>& sources, std::vector<std::string> extra = {}) {
        std::vector<std::string> argv = {GYROD_BIN, "--socket", socket, "--state-dir", dir / "state"};
        for (const auto& s : sources) {
            argv.push_back("--source");
            argv.push_back(s);
        }
        argv.insert(argv.end(), extra.begin(), extra.end());
        proc = std::make_unique<test::Process>(argv, dir / "gyrod.log");
    }
    std::string log() const { return test::read_file(dir / "gyrod.log"); }
};

client::Connection connect(Gyrod& g) {
    auto c = test::connect_when_up(g.socket);
    INFO(g.log());
    REQUIRE(c.ok());
    auto v = c->read_line(3000);
    REQUIRE(v.ok());
    REQUIRE(*v);
    auto j = nlohmann::json::parse(**v);
    CHECK(j["class"] == "VERSION");
    CHECK(j["proto"] == 1);
    return std::move(*c);
}

std::string reply(client::Connection& c, const std::string& request, const std::string& want_class) {
    REQUIRE(c.send(request).ok());
    for (int i = 0; i < 10000; ++i) {
        auto line = c.read_line(3000);
        REQUIRE(line.ok());
        REQUIRE(*line);
        if (client::line_class(**line) == want_class) return **line;
    }
    FAIL("no " << want_class << " reply");
    return {};
}
}  // namespace

TEST_CASE("gyrod serves VERSION, RATE lines at the source rate, and a bias within 3 sigma of the truth", "[system]") {
    const std::string uri = "sim:seed=21,rate=200";
    Gyrod g({uri});
    auto c = connect(g);
    REQUIRE(c.send(R"({"cmd":"watch"})").ok());
    std::vector<client::Rate> rates;
    const auto start = Clock::now();
    Clock::time_point first_rate;
    while (Clock::now() - start < std::chrono::seconds(8)) {
        auto line = c.read_line(1000);
        REQUIRE(line.ok());
        if (!*line) continue;
        if (auto r = client::parse_rate(**line)) {
            if (rates.empty()) first_rate = Clock::now();
            rates.push_back(*r);
        }
    }
    const double span_s = std::chrono::duration<double>(Clock::now() - first_rate).count();
    REQUIRE(rates.size() > 100);
    // The source rate by the samples' own times: exact. By the wall clock:
    // never faster than real time, and slower only by what a loaded machine
    // delays (a shared CI machine has shown 14 %), not by a pacing fault.
    const double sample_rate_hz =
        double(rates.back().seq - rates.front().seq) / (double(rates.back().t_ns - rates.front().t_ns) * 1e-9);
    const double rate_hz = double(rates.size() - 1) / span_s;
    INFO("received " << rates.size() << " RATE lines in " << span_s << " s; sample times at " << sample_rate_hz
                     << " Hz");
    CHECK(sample_rate_hz == Approx(200).epsilon(0.01));
    CHECK(rate_hz < 200 * 1.25);
    CHECK(rate_hz > 200 * 0.5);
    for (size_t i = 1; i < rates.size(); ++i) REQUIRE(rates[i].seq == rates[i - 1].seq + 1);

    const client::Rate& last = rates.back();
    CHECK(last.state == "calibrated");
    // The simulator is deterministic: replay it to the last served seq for the truth.
    auto parsed = SourceUri::parse(uri);
    REQUIRE(parsed.ok());
    auto cfg = sim_config_from_uri(*parsed, nullptr);
    REQUIRE(cfg.ok());
    GyroSimulator sim(*cfg);
    ImuSample s;
    SimTruth t;
    for (uint64_t i = 0; i <= last.seq; ++i) sim.next(s, t);
    for (int a = 0; a < 3; ++a) {
        INFO("axis " << a << " bias " << last.bias[a] << " truth " << t.bias_rad_s[a] << " sigma "
                     << last.bias_sigma[a]);
        CHECK(std::abs(last.bias[a] - t.bias_rad_s[a]) < 3 * last.bias_sigma[a]);
        // Corrected rate = raw - bias: near zero on a still platform.
        CHECK(std::abs(last.gyro[a]) < 0.1);
    }
}

TEST_CASE("malformed and over-long requests get ERROR and the connection stays usable", "[system]") {
    Gyrod g({"sim:seed=22"});
    auto c = connect(g);
    auto err = reply(c, "{this is not json", "ERROR");
    CHECK(err.find("malformed JSON") != std::string::npos);
    err = reply(c, R"({"cmd":"fly"})", "ERROR");
    CHECK(err.find("unknown command") != std::string::npos);
    err = reply(c, std::string(70000, 'x'), "ERROR");
    CHECK(err.find("longer than 65536") != std::string::npos);
    auto status = nlohmann::json::parse(reply(c, R"({"cmd":"status"})", "STATUS"));
    REQUIRE(status["devices"].size() == 1);
    CHECK(status["devices"][0]["device"] == "sim-sim0-s22");
    auto devices = nlohmann::json::parse(reply(c, R"({"cmd":"devices"})", "DEVICES"));
    CHECK(devices["devices"][0]["rate_hz"] == 200.0);
    // And watch still works on the same connection.
    REQUIRE(c.send(R"({"cmd":"watch"})").ok());
    bool got_rate = false;
    for (int i = 0; i < 200 && !got_rate; ++i) {
        auto line = c.read_line(2000);
        REQUIRE(line.ok());
        got_rate = *line && client::parse_rate(**line).has_value();
    }
    CHECK(got_rate);
}

TEST_CASE("SIGTERM shuts gyrod down cleanly and persists the bias", "[system][threads]") {
    Gyrod g({"sim:seed=23"});
    auto c = connect(g);
    REQUIRE(c.send(R"({"cmd":"watch"})").ok());
    bool calibrated = false;
    const auto start = Clock::now();
    while (!calibrated && Clock::now() - start < std::chrono::seconds(10)) {
        auto line = c.read_line(1000);
        REQUIRE(line.ok());
        if (*line)
            if (auto r = client::parse_rate(**line)) calibrated = r->state == "calibrated";
    }
    REQUIRE(calibrated);
    CHECK(g.proc->stop(SIGTERM) == 0);
    const std::string log = g.log();
    CHECK(log.find("shutting down") != std::string::npos);
    CHECK(test::read_file(g.dir / "state/sim-sim0-s23.state").find("\"crc32\"") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(g.socket));  // socket file removed
}

TEST_CASE("bad command lines fail at startup with a clear message", "[system]") {
    test::TempDir dir;
    {
        test::Process p({GYROD_BIN, "--socket", dir / "s", "--state-dir", dir.path(), "--source", "sim:colour=red"},
                        dir / "log");
        for (int i = 0; i < 100 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
        CHECK(p.stop() == 1);
    }
    CHECK(test::read_file(dir / "log").find("unknown key 'colour'") != std::string::npos);
}

TEST_CASE("gyrod uses the CNN, and a corrupt weight file falls back to the classical estimator", "[system][cnn]") {
    for (const bool corrupt : {false, true}) {
        test::TempDir wdir;
        std::vector<std::string> extra;
        if (corrupt) {
            FILE* f = std::fopen((wdir / "bad.json").c_str(), "w");
            std::fputs("{\"format\":\"gyrod-cnn\",\"version\":1,", f);  // truncated
            std::fclose(f);
            extra = {"--weights", wdir / "bad.json"};
        }
        Gyrod g({"sim:seed=24"}, extra);
        auto c = connect(g);
        std::string method;
        const auto start = Clock::now();
        while (Clock::now() - start < std::chrono::seconds(10)) {
            auto st = nlohmann::json::parse(reply(c, R"({"cmd":"status"})", "STATUS"));
            if (st["devices"][0]["state"] == "calibrated") {
                method = st["devices"][0]["method"];
                break;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(200));
        }
        INFO(g.log());
        CHECK(method == (corrupt ? "mean" : "cnn"));
        if (corrupt) CHECK(g.log().find("falling back to the classical estimator") != std::string::npos);
    }
}
