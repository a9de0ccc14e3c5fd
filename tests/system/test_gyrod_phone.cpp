// System tier: the real gyrod fed by tools/gyro-phone-sim over ptys, UDP and
// TCP, in every phone format; served rates and times checked against the
// simulator's truth.
#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "drivers/sim_source.h"
#include "support/gyrod_fixture.h"

using namespace gyrod;
using Clock = std::chrono::steady_clock;

namespace {

struct TruthRow {
    int64_t t_ns;
    Vec3 gyro, bias;
};

std::vector<TruthRow> read_truth(const std::string& path) {
    std::vector<TruthRow> out;
    std::ifstream in(path);
    std::string line;
    while (std::getline(in, line)) {
        TruthRow r{};
        char c;
        std::istringstream s(line);
        if (s >> r.t_ns >> c >> r.gyro.x() >> c >> r.gyro.y() >> c >> r.gyro.z() >> c >> r.bias.x() >> c >>
            r.bias.y() >> c >> r.bias.z())
            out.push_back(r);
    }
    return out;
}

struct PhoneRun {
    test::TempDir dir;
    std::string socket = dir / "s";
    std::unique_ptr<test::Process> phone, gyrod;

    // `to` and `source` may contain {dir} and {port}.
    PhoneRun(const std::string& format, std::string to, std::string source, std::vector<std::string> phone_args,
             double seconds, int port = 0, bool gyrod_first = false) {
        auto expand = [&](std::string s) {
            for (size_t p; (p = s.find("{dir}")) != std::string::npos;) s.replace(p, 5, dir.path());
            for (size_t p; (p = s.find("{port}")) != std::string::npos;) s.replace(p, 6, std::to_string(port));
            return s;
        };
        to = expand(to);
        source = expand(source);
        std::vector<std::string> pa = {std::string(GYROD_TOOLS_DIR) + "/gyro-phone-sim",
                                       "--format",
                                       format,
                                       "--to",
                                       to,
                                       "--seconds",
                                       std::to_string(seconds),
                                       "--truth",
                                       dir / "truth.csv"};
        pa.insert(pa.end(), phone_args.begin(), phone_args.end());
        const std::vector<std::string> ga = {GYROD_BIN,     "--source",    source,     "--socket", socket,
                                             "--state-dir", dir / "state", "--config", "/dev/null"};
        if (gyrod_first) {
            gyrod = std::make_unique<test::Process>(ga, dir / "gyrod.log");
            std::this_thread::sleep_for(std::chrono::milliseconds(300));
            phone = std::make_unique<test::Process>(pa, dir / "phone.log");
        } else {
            phone = std::make_unique<test::Process>(pa, dir / "phone.log");
            // The pty link or listening socket exists before gyrod looks for it.
            std::this_thread::sleep_for(std::chrono::milliseconds(400));
            gyrod = std::make_unique<test::Process>(ga, dir / "gyrod.log");
        }
    }
    std::string log() const { return test::read_file(dir / "gyrod.log") + test::read_file(dir / "phone.log"); }
    client::Connection connect() {
        auto c = test::connect_when_up(socket);
        INFO(log());
        REQUIRE(c.ok());
        auto v = c->read_line(3000);
        REQUIRE((v.ok() && *v));
        return std::move(*c);
    }
};

// RATE lines (and DEVICE states) for `seconds`.
struct Watched {
    std::vector<client::Rate> rates;
    std::vector<std::string> device_states;
};
Watched watch_for(client::Connection& c, double seconds) {
    Watched w;
    REQUIRE(c.send(R"({"cmd":"watch","raw":true})").ok());
    const auto t0 = Clock::now();
    while (Clock::now() - t0 < std::chrono::duration<double>(seconds)) {
        auto line = c.read_line(500);
        REQUIRE(line.ok());  // the connection is never dropped
        if (!*line) continue;
        if (client::line_class(**line) == "DEVICE")
            w.device_states.push_back(nlohmann::json::parse(**line)["state"].get<std::string>());
        if (auto r = client::parse_rate(**line)) w.rates.push_back(*r);
    }
    return w;
}

// Aligns served rates to the truth by value and walks both in step. Returns
// the truth index of each served sample (-1 where the walk lost it).
std::vector<long> align(const std::vector<client::Rate>& rates, const std::vector<TruthRow>& truth) {
    std::vector<long> idx(rates.size(), -1);
    auto same = [&](const client::Rate& r, const TruthRow& t) {
        for (int a = 0; a < 3; ++a)
            if (std::abs(r.raw[a] - t.gyro[a]) > 2e-5) return false;
        return true;
    };
    size_t j = 0;
    for (size_t i = 0; i < rates.size(); ++i) {
        size_t k = j;
        while (k < truth.size() && !same(rates[i], truth[k])) ++k;
        if (k == truth.size()) continue;
        idx[i] = long(k);
        j = k + 1;
    }
    return idx;
}

// The phone is stopped: its truth, and where each served sample sits in it.
// Every served sample must be one the phone sent.
struct Served {
    std::vector<TruthRow> truth;
    std::vector<long> idx;
};
Served served_against_truth(PhoneRun& run, const Watched& w, size_t min_rates) {
    run.phone->stop();
    Served out{read_truth(run.dir / "truth.csv"), {}};
    INFO(run.log());
    REQUIRE(w.rates.size() > min_rates);
    out.idx = align(w.rates, out.truth);
    CHECK(std::count(out.idx.begin(), out.idx.end(), -1L) == 0);
    return out;
}

void check_bias(const client::Rate& last, const std::vector<TruthRow>& truth) {
    REQUIRE(!truth.empty());
    for (int a = 0; a < 3; ++a) {
        INFO("axis " << a << " served " << last.bias[a] << " truth " << truth.back().bias[a] << " sigma "
                     << last.bias_sigma[a]);
        CHECK(std::abs(last.bias[a] - truth.back().bias[a]) < 4 * last.bias_sigma[a] + 1e-4);
    }
}

}  // namespace

TEST_CASE("phone: each format over a pty is auto-detected and served within noise of the truth", "[system][phone]") {
    int seed = 80;
    for (const char* format : {"hyperimu", "sensorstream", "phyphox", "csv"}) {
        DYNAMIC_SECTION(format) {
            const std::string sim = "--sim=sim:seed=" + std::to_string(seed) + ",rate=200,bi=0,rrw=0";
            PhoneRun run(format, "pty:{dir}/phone", "serial:{dir}/phone,115200,format=auto,rate=200", {sim}, 6.5);
            auto c = run.connect();
            const Watched w = watch_for(c, 4.5);
            const auto [truth, idx] = served_against_truth(run, w, 600);
            INFO(run.log());
            CHECK(run.log().find(std::string("format auto-detected as ") + format) != std::string::npos);
            for (size_t i = 1; i < idx.size(); ++i) CHECK(idx[i] == idx[i - 1] + 1);  // none lost
            CHECK(w.rates.back().state == "calibrated");
            check_bias(w.rates.back(), truth);
            // The whole IMU: sensorstream and csv lines carry the accelerometer,
            // hyperimu and phyphox here only the gyro, whose records then have no accel at all.
            const bool sends_accel = std::string(format) == "sensorstream" || std::string(format) == "csv";
            size_t with_accel = 0;
            for (const auto& r : w.rates) with_accel += r.has_accel ? 1 : 0;
            CHECK(with_accel == (sends_accel ? w.rates.size() : 0));
            const auto& a = w.rates.back().accel;
            if (sends_accel) CHECK(std::hypot(a[0], a[1], a[2]) == Approx(9.81).margin(0.3));
            CHECK(w.rates.back().has_gyro_sigma);
        }
        ++seed;
    }
}

TEST_CASE("phone: sensorstream over UDP, hyperimu over TCP in both directions", "[system][phone]") {
    const int port = 20000 + int(::getpid() % 20000);
    struct Case {
        const char *name, *format, *to, *source;
        bool gyrod_first;
    };
    const Case cases[] = {
        {"udp", "sensorstream", "udp:127.0.0.1:{port}", "udp:127.0.0.1:{port},format=sensorstream,rate=200", true},
        {"tcp-listen", "hyperimu", "tcp:127.0.0.1:{port}", "tcp-listen::{port},format=hyperimu,rate=200", true},
        {"tcp", "hyperimu", "tcp-listen::{port}", "tcp:127.0.0.1:{port},format=hyperimu,rate=200", false},
    };
    int k = 0;
    for (const Case& cs : cases) {
        DYNAMIC_SECTION(cs.name) {
            PhoneRun run(cs.format, cs.to, cs.source, {"--sim=sim:seed=90,rate=200,bi=0,rrw=0"}, 6.5, port + k,
                         cs.gyrod_first);
            auto c = run.connect();
            const Watched w = watch_for(c, 4.5);
            const auto truth = served_against_truth(run, w, 600).truth;
            INFO(run.log());
            check_bias(w.rates.back(), truth);
        }
        ++k;
    }
}

TEST_CASE("phone: 10 % garbage lines lose no valid sample, 200 ppm skew and 5 ms jitter map to < 2 ms",
          "[system][phone]") {
    PhoneRun run(
        "hyperimu", "pty:{dir}/phone", "serial:{dir}/phone,115200,format=hyperimu,rate=200",
        {"--sim=sim:seed=95,rate=200,bi=0,rrw=0", "--garbage-pct", "10", "--skew-ppm", "200", "--jitter-ms", "5"}, 15);
    auto c = run.connect();
    const Watched w = watch_for(c, 13.0);
    const nlohmann::json st = test::status_json(c);
    const auto [truth, idx] = served_against_truth(run, w, 2000);
    INFO(run.log());
    size_t lost = 0;
    for (size_t i = 1; i < idx.size(); ++i)
        if (idx[i] >= 0 && idx[i - 1] >= 0) lost += size_t(idx[i] - idx[i - 1] - 1);
    CHECK(lost == 0);
    // Served times: strictly increasing, and after 10 s of stream within 2 ms (median) of the truth.
    std::vector<double> err_ms;
    for (size_t i = 0; i < w.rates.size(); ++i) {
        if (i > 0) REQUIRE(w.rates[i].t_ns > w.rates[i - 1].t_ns);
        if (idx[i] < 0) continue;
        const TruthRow& t = truth[size_t(idx[i])];
        if (t.t_ns - truth.front().t_ns > int64_t(10e9))
            err_ms.push_back(std::abs(double(w.rates[i].t_ns - t.t_ns)) * 1e-6);
    }
    REQUIRE(err_ms.size() > 300);
    std::sort(err_ms.begin(), err_ms.end());
    const double median = err_ms[err_ms.size() / 2];
    INFO("median |t error| after 10 s " << median << " ms, p90 " << err_ms[err_ms.size() * 9 / 10] << " ms");
    std::fprintf(stderr, "phone clock mapping: median |t error| after 10 s %.3f ms, p90 %.3f ms over %zu samples\n",
                 median, err_ms[err_ms.size() * 9 / 10], err_ms.size());
    // The mapping and the skew are judged where the machine keeps time: on
    // an emulated CPU (GYROD_EMULATED_CPU) a loaded host stalls the guest for
    // milliseconds, which moves the transport delay's floor that both are
    // fitted to. There they are printed, not judged.
    const char* emulated = std::getenv("GYROD_EMULATED_CPU");
    const bool judge_timing = !(emulated && *emulated);
    if (judge_timing)
        CHECK(median < 2.0);
    else
        WARN("clock mapping not judged on an emulated CPU (" << emulated << "): median " << median << " ms");
    const auto& h = st["devices"][0]["source_health"];
    INFO(h.dump());
    double rejected = 0;
    for (const char* k : {"rejected_binary", "rejected_field_count", "rejected_bad_number", "rejected_non_finite",
                          "rejected_absurd", "rejected_too_long"})
        rejected += h[k].get<double>();
    CHECK(rejected > 100);
    CHECK(h["rejected_too_long"].get<double>() > 0);
    CHECK(h["rejected_non_finite"].get<double>() > 0);
    // The skew is the slope of the transport delay's floor: a floor that
    // rises because the machine falls behind looks the same.
    const double skew_ppm = h["clock_skew_ppm"].get<double>();
    std::fprintf(stderr, "phone clock skew: %.1f ppm (the sender's: -200 ppm)\n", skew_ppm);
    if (judge_timing)
        CHECK(skew_ppm == Approx(-200).margin(60));
    else
        WARN("clock skew not judged on an emulated CPU (" << emulated << "): " << skew_ppm << " ppm");
    CHECK(st["devices"][0]["rate_measured_hz"].get<double>() == Approx(200).epsilon(0.02));
}

TEST_CASE("phone: an unplugged pty and a reset TCP link keep clients connected and resume", "[system][phone]") {
    const int port = 40000 + int(::getpid() % 20000);
    struct Case {
        const char *name, *to, *source;
        bool gyrod_first;
    };
    const Case cases[] = {
        {"pty", "pty:{dir}/phone", "serial:{dir}/phone,115200,format=hyperimu,rate=200", false},
        {"tcp", "tcp:127.0.0.1:{port}", "tcp-listen::{port},format=hyperimu,rate=200", true},
    };
    for (const Case& cs : cases) {
        DYNAMIC_SECTION(cs.name) {
            PhoneRun run("hyperimu", cs.to, cs.source,
                         {"--sim=sim:seed=97,rate=200,bi=0,rrw=0", "--unplug-at", "3", "--unplug-for", "2"}, 9, port,
                         cs.gyrod_first);
            auto c = run.connect();
            const Watched w = watch_for(c, 7.5);
            INFO(run.log());
            REQUIRE(!w.rates.empty());
            // no-data while unplugged, then data again; the client stayed on throughout.
            CHECK(std::find(w.device_states.begin(), w.device_states.end(), "no-data") != w.device_states.end());
            const auto last_time = w.rates.back().t_ns;
            const auto first_time = w.rates.front().t_ns;
            CHECK(double(last_time - first_time) * 1e-9 > 5.0);
            CHECK(w.rates.back().state == "calibrated");
        }
    }
}

namespace {
// Seconds from `path` existing to the next RATE on `c` (a watch), at most `limit_s`.
double seconds_from_appearance_to_rate(client::Connection& c, const std::string& path, double limit_s) {
    while (::access(path.c_str(), F_OK) != 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const auto appeared = Clock::now();
    while (Clock::now() - appeared < std::chrono::duration<double>(limit_s)) {
        auto line = c.read_line(100);
        REQUIRE(line.ok());
        if (*line && client::parse_rate(**line)) break;
    }
    return std::chrono::duration<double>(Clock::now() - appeared).count();
}
}  // namespace

TEST_CASE("phone: a tty that appears 20 s after start, or comes back after 14 s, serves within 2 s",
          "[system][phone]") {
    // Before: the start backoff (1, 2, 4, 8, 16 s) found the first at 31 s, and
    // the reconnect backoff (capped at 5 s) the second up to 5 s late.
    // A machine too slow or too loaded (an emulated board) to start gyrod
    // at once is given that much more: the time it took to come up.
    test::TempDir dir;
    const std::string link = dir / "phone";
    const auto started = std::chrono::steady_clock::now();
    auto gyrod =
        test::start_gyrod(dir, "serial:" + link + ",115200,format=hyperimu,rate=200", {"--config", "/dev/null"});
    auto c = test::connect_gyrod(dir);
    const double startup_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    INFO("gyrod came up in " << startup_s << " s");
    REQUIRE(c.send(R"({"cmd":"watch"})").ok());
    std::this_thread::sleep_for(std::chrono::seconds(20));
    test::Process phone(
        {std::string(GYROD_TOOLS_DIR) + "/gyro-phone-sim", "--format", "hyperimu", "--to", "pty:" + link, "--seconds",
         "40", "--sim=sim:seed=5,rate=200", "--unplug-at", "3", "--unplug-for", "14"},
        dir / "phone.log");
    const double first_s = seconds_from_appearance_to_rate(c, link, 10);
    INFO(test::read_file(dir / "log") << test::read_file(dir / "phone.log"));
    CHECK(first_s < 2.0 + startup_s);
    while (::access(link.c_str(), F_OK) == 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    for (;;) {  // the lines already sent before the unplug
        auto line = c.read_line(200);
        REQUIRE(line.ok());
        if (!*line) break;
    }
    const double again_s = seconds_from_appearance_to_rate(c, link, 10);
    INFO(test::read_file(dir / "log") << test::read_file(dir / "phone.log"));
    CHECK(again_s < 2.0 + startup_s);
    WARN("a tty appearing 20 s after start served in " << first_s << " s; one back after 14 s in " << again_s
                                                       << " s (gyrod came up in " << startup_s << " s)");
}

TEST_CASE("phone: duplicated and reordered lines are dropped and counted, the served stream stays in order",
          "[system][phone]") {
    PhoneRun run("csv", "pty:{dir}/phone", "serial:{dir}/phone,115200,format=csv,rate=200",
                 {"--sim=sim:seed=98,rate=200,bi=0,rrw=0", "--dup-pct", "5", "--reorder-pct", "5"}, 6);
    auto c = run.connect();
    const Watched w = watch_for(c, 4.0);
    const nlohmann::json st = test::status_json(c);
    INFO(run.log());
    REQUIRE(w.rates.size() > 500);
    for (size_t i = 1; i < w.rates.size(); ++i) REQUIRE(w.rates[i].t_ns > w.rates[i - 1].t_ns);
    const auto& h = st["devices"][0]["source_health"];
    INFO(h.dump());
    CHECK(h["duplicates"].get<double>() > 10);
    CHECK(h["out_of_order"].get<double>() > 10);
}

TEST_CASE("phone: gyro-phone-sim plays a recording as a phone would, gyrod serves it over UDP", "[system][phone]") {
    test::TempDir rec;
    int st = 0;
    {
        test::Process sim(
            {std::string(GYROD_TOOLS_DIR) + "/gyro-sim", "--seconds", "8", "--seed", "4", "-o", rec / "rec.csv"},
            rec / "sim.log");
        for (int i = 0; i < 400 && sim.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(25));
        st = sim.stop();
    }
    REQUIRE(st == 0);
    const int port = 50000 + int(::getpid() % 10000);
    PhoneRun run("csv", "udp:127.0.0.1:{port}", "udp:127.0.0.1:{port},format=csv,rate=200", {"--file", rec / "rec.csv"},
                 6.5, port, true);
    auto c = run.connect();
    const Watched w = watch_for(c, 4.5);
    const auto [truth, idx] = served_against_truth(run, w, 600);
    INFO(run.log());
    // The recording's own true-bias columns.
    std::ifstream in(rec / "rec.csv");
    std::string header, first;
    std::getline(in, header);
    std::getline(in, first);
    std::vector<double> cols;
    std::stringstream ss(first);
    for (std::string f; std::getline(ss, f, ',');) cols.push_back(std::stod(f));
    REQUIRE(cols.size() >= 11);
    const client::Rate& last = w.rates.back();
    for (int a = 0; a < 3; ++a) {
        INFO("axis " << a << " served " << last.bias[a] << " recorded truth " << cols[8 + size_t(a)]);
        CHECK(std::abs(last.bias[a] - cols[8 + size_t(a)]) < 4 * last.bias_sigma[a] + 1e-3);
    }
}
