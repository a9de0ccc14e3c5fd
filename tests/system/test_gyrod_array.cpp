// System tier, virtual devices on real data: six file: sources replaying the
// Xsens DOT recordings x_stat_1..6 as one array, through the real gyrod.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "drivers/csv_recording.h"
#include "support/gyrod_fixture.h"

using namespace gyrod;

namespace {
constexpr double kStepRadS = 5e-3;  // the bias step one member gets halfway
constexpr double kStepAtS = 60;     // recording time of the step (s)

// x_stat_3.csv with kStepRadS added to w_x (deg/s) from kStepAtS on.
void write_stepped_copy(const std::string& from, const std::string& to) {
    std::ifstream in(from);
    std::ofstream out(to);
    std::string line;
    std::getline(in, line);
    out << line << "\n";
    while (std::getline(in, line)) {
        std::vector<std::string> f;
        std::stringstream ss(line);
        for (std::string cell; std::getline(ss, cell, ',');) f.push_back(cell);
        if (f.size() >= 10 && std::stod(f[0]) >= kStepAtS && std::stod(f[7]) != 0)
            f[7] = std::to_string(std::stod(f[7]) + kStepRadS * 180 / M_PI);
        for (size_t i = 0; i < f.size(); ++i) out << (i ? "," : "") << f[i];
        out << "\n";
    }
}

// The mean of a recording's gyro over [from_s, to_s) of its time.
Vec3 label_of(const std::string& path, double from_s, double to_s) {
    auto rec = read_csv_recording(path);
    REQUIRE(rec.ok());
    Vec3 sum = Vec3::Zero();
    size_t n = 0;
    const int64_t t0 = rec->samples.front().t_ns;
    for (const auto& s : rec->samples) {
        const double t = double(s.t_ns - t0) * 1e-9;
        if (t >= from_s && t < to_s) {
            sum += s.gyro_rad_s;
            ++n;
        }
    }
    return sum / double(n);
}

// Reads what the watcher has for `ms`; the newest RATE.
std::optional<client::Rate> drain(client::Connection& w, int ms) {
    std::optional<client::Rate> newest;
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
    while (std::chrono::steady_clock::now() < until) {
        auto line = w.read_line(10);
        REQUIRE(line.ok());
        if (*line)
            if (auto r = client::parse_rate(**line)) newest = r;
    }
    return newest;
}

nlohmann::json array_status(client::Connection& c) {
    const auto st = test::status_json(c);
    for (const auto& d : st["devices"])
        if (d["device"] == "array") return d;
    FAIL("no virtual device in STATUS");
    return {};
}
}  // namespace

TEST_CASE(
    "a virtual device over six real recordings: calibrated within 3 sigma of the label mean, and a member with "
    "a 5 mrad/s step is excluded within 2 s",
    "[system][array][data]") {
    const std::string dir = test::shared_data_dir() + "/xsens-dot";
    if (!std::filesystem::exists(dir)) test::skip("no real recordings at " + dir + " (set GYROD_DATA_DIR)");
    test::TempDir tmp;
    std::vector<std::string> paths, ids;
    for (int i = 1; i <= 6; ++i) paths.push_back(dir + "/x_stat_" + std::to_string(i) + ".csv");
    const std::string stepped = tmp / "x_stat_3_step.csv";
    write_stepped_copy(paths[2], stepped);
    paths[2] = stepped;
    // Each member's label: its recording's mean (the stepped one's before the step).
    Vec3 label = Vec3::Zero();
    for (size_t i = 0; i < paths.size(); ++i) label += label_of(paths[i], 0, i == 2 ? kStepAtS : 1e9) / 6.0;
    std::vector<std::string> argv = {GYROD_BIN, "--config",    "/dev/null",  "--socket",
                                     tmp / "s", "--state-dir", tmp / "state"};
    std::string members;
    for (const auto& p : paths) {
        argv.insert(argv.end(), {"--source", "file:" + p + ",speed=10"});
        const std::string id = "file-" + std::filesystem::path(p).filename().string();
        ids.push_back(id);
        members += "," + id;
    }
    // Equal weights, so the truth of the virtual bias is the plain mean of the members' labels.
    argv.insert(argv.end(), {"--virtual", "array=" + members.substr(1) + ",weights=equal"});
    test::Process g(argv, tmp / "log");
    auto c = test::connect_gyrod(tmp);
    auto watcher = test::connect_gyrod(tmp);
    REQUIRE(watcher.send(R"({"cmd":"watch","device":"array"})").ok());

    // The first calibrated record: after about 1 s of stillness.
    std::optional<client::Rate> first;
    while (!first) {
        auto line = watcher.read_line(5000);
        REQUIRE((line.ok() && *line));
        if (auto r = client::parse_rate(**line); r && client::is_calibrated_state(r->state)) first = r;
    }
    for (int a = 0; a < 3; ++a) {
        INFO("axis " << a << ": bias " << first->bias[a] << " label mean " << label[a] << " sigma "
                     << first->bias_sigma[a]);
        CHECK(std::fabs(first->bias[a] - label[a]) <= 3 * first->bias_sigma[a]);
    }
    auto st = array_status(c);
    INFO(st.dump());
    REQUIRE(st["members"].size() == 6);
    for (const auto& m : st["members"]) CHECK(m["health"] == "healthy");
    CHECK(st["rate_hz"].get<double>() == Approx(120.0).epsilon(0.02));  // the grid: the members' 120 Hz

    // The step: the member is excluded within 2 s of it, and the others serve on.
    bool excluded = false;
    for (int i = 0; i < 200 && !excluded; ++i) {
        drain(watcher, 50);  // a watcher that stops reading would be dropped
        st = array_status(c);
        excluded = st["members"][2]["health"] == "disagrees";
    }
    INFO(st.dump());
    REQUIRE(excluded);
    const double at_s = st["members"][2]["excluded_at_s"].get<double>();
    CHECK(at_s > kStepAtS);
    CHECK(at_s <= kStepAtS + 2);
    for (int k : {0, 1, 3, 4, 5}) CHECK(st["members"][size_t(k)]["health"] == "healthy");
    drain(watcher, 50);
    st = array_status(c);  // a sample after the exclusion took effect
    if (st["members"][2]["health"] != "healthy") CHECK(st["members"][2]["weight"] == 0);
    CHECK(test::read_file(tmp / "log").find("member " + ids[2] + " excluded: it disagrees") != std::string::npos);

    // What it serves then: STATUS has the newest sample's bias and the members' health at
    // the same instant (the watcher's records may lag behind on a loaded machine). Against the
    // label mean of the members serving, of the same epoch (the bias drifts): each one's mean
    // over the 30 s of recording before the exclusion.
    // (Were the stepped member back already, its own calibration having caught up, its label
    // is its mean since the step.)
    Vec3 truth = Vec3::Zero();
    int serving = 0;
    for (size_t i = 0; i < 6; ++i)
        if (st["members"][i]["health"] == "healthy") {
            truth += label_of(paths[i], i == 2 ? kStepAtS : at_s - 30, i == 2 ? at_s + 0.5 : at_s);
            ++serving;
        }
    REQUIRE(serving >= 5);
    truth /= double(serving);
    // The stepped member kept in would be 5/6 mrad/s off. The members' sigma carries their
    // bias wander (the flicker floor), so the array's does too and 3 sigma holds.
    for (int a = 0; a < 3; ++a) {
        const double bias = st["bias"][size_t(a)].get<double>(), sigma = st["bias_sigma"][size_t(a)].get<double>();
        INFO("axis " << a << ": bias " << bias << " label mean of the " << serving << " serving " << truth[a]
                     << " sigma " << sigma);
        std::printf("after the exclusion, axis %d: %.2f sigma off (sigma %.2g rad/s)\n", a,
                    std::fabs(bias - truth[a]) / sigma, sigma);
        CHECK(std::fabs(bias - truth[a]) <= 3 * sigma);
        CHECK(std::fabs(bias - truth[a]) <= 0.083e-3);  // and no worse than one IMU's 10 s mean
    }
}

TEST_CASE("virtual devices: a bad spec or an unknown member is a startup error that names it", "[system][array]") {
    test::TempDir tmp;
    const auto run = [&](const std::string& spec) {
        test::Process g({GYROD_BIN, "--config", "/dev/null", "--source", "sim:seed=1", "--source", "sim:seed=2",
                         "--socket", tmp / "s", "--state-dir", tmp / "state", "--virtual", spec},
                        tmp / "log");
        for (int i = 0; i < 100 && g.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
        const int code = g.stop();
        return std::make_pair(code, test::read_file(tmp / "log"));
    };
    auto [code, log] = run("pair=sim-sim0-s1,sim-sim0-s9");
    CHECK(code == 1);
    CHECK(log.find("no device sim-sim0-s9") != std::string::npos);
    std::tie(code, log) = run("pair=sim-sim0-s1");
    CHECK(code != 0);
    CHECK(log.find("2 to 16 members") != std::string::npos);
    std::tie(code, log) = run("pair=sim-sim0-s1,sim-sim0-s2,weights=loud");
    CHECK(code != 0);
    CHECK(log.find("weights=auto or weights=equal") != std::string::npos);
}
