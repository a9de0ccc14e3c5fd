#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>

#include "drivers/csv_recording.h"
#include "support/test_support.h"

using namespace gyrod;

namespace {
// A small phyphox-style export with the given separator and decimal mark.
std::string phyphox(char sep, char dec) {
    auto num = [&](const char* s) {
        std::string o(s);
        for (char& c : o)
            if (c == '.') c = dec;
        return o;
    };
    std::string s;
    const char* h[] = {"\"Time (s)\"", "\"Gyroscope x (rad/s)\"", "\"Gyroscope y (rad/s)\"", "\"Gyroscope z (rad/s)\"",
                       "\"Absolute (rad/s)\""};
    for (int i = 0; i < 5; ++i) s += std::string(h[i]) + (i < 4 ? std::string(1, sep) : "\n");
    const char* rows[][5] = {{"0.000", "0.010", "-0.020", "0.030", "0.037"},
                             {"0.005", "0.011", "-0.021", "0.031", "0.039"},
                             {"0.010", "0.012", "-0.022", "0.032", "0.040"}};
    for (auto& r : rows)
        for (int i = 0; i < 5; ++i) s += num(r[i]) + (i < 4 ? std::string(1, sep) : "\n");
    return s;
}
}  // namespace

TEST_CASE("phyphox exports read in every separator and decimal variant", "[csv]") {
    for (char sep : {',', '\t', ';'}) {
        for (char dec : {'.', ','}) {
            if (sep == ',' && dec == ',') continue;  // not a format phyphox writes
            INFO("separator " << int(sep) << " decimal " << dec);
            auto r = parse_csv_recording(phyphox(sep, dec));
            REQUIRE(r.ok());
            CHECK(r->format == "phyphox");
            REQUIRE(r->samples.size() == 3);
            CHECK(r->samples[2].gyro_rad_s.x() == Approx(0.012));
            CHECK(r->samples[2].gyro_rad_s.y() == Approx(-0.022));
            CHECK(r->samples[1].t_ns == 5000000);
            CHECK(r->rate_hz == Approx(200.0));
        }
    }
}

TEST_CASE("deg/s headers are converted and non-finite and zero rows are counted", "[csv]") {
    const std::string text =
        "Time,phi,theta,psi,f_x,f_y,f_z,w_x,w_y,w_z,\n"
        "0,0,0,0,0,0,0,0,0,0,\n"
        "0.01,1,2,3,0.1,0.2,9.8,1.0,-2.0,0.5,\n"
        "0.02,1,2,3,0.1,0.2,9.8,NaN,-2.0,0.5,\n"
        "0.03,1,2,3,0.1,0.2,Infinity,1.0,-2.0,0.5,\n"
        "0.04,1,2,3,0.1,0.2,9.8,1.0,-2.0\n"
        "0.05,1,2,3,0.1,0.2,9.8,1.0,-2.0,abc,\n"
        "0.06,1,2,3,0.1,0.2,9.8,1.5,-2.0,0.5,\n";
    auto r = parse_csv_recording(text);
    REQUIRE(r.ok());
    CHECK(r->format == "xsens-dot");
    CHECK(r->report.skipped_zero_start == 1);
    CHECK(r->report.skipped_nonfinite == 2);
    CHECK(r->report.skipped_malformed == 2);
    CHECK(r->report.kept == 2);
    CHECK_FALSE(r->report.warnings.empty());
    CHECK(r->samples[0].gyro_rad_s.x() == Approx(1.0 * kPi / 180));
    CHECK(r->samples[1].gyro_rad_s.x() == Approx(1.5 * kPi / 180));
    CHECK(r->samples[0].has_accel);
    CHECK(r->samples[0].accel_m_s2.z() == Approx(9.8));

    auto g =
        parse_csv_recording("t,Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s)\n0,180,0,0\n1,90,0,0\n");
    REQUIRE(g.ok());
    CHECK(g->samples[0].gyro_rad_s.x() == Approx(kPi));
}

TEST_CASE("CSV errors are clear", "[csv]") {
    CHECK_FALSE(parse_csv_recording("").ok());
    auto no_gyro = parse_csv_recording("t,a,b\n0,1,2\n");
    REQUIRE_FALSE(no_gyro.ok());
    CHECK(no_gyro.error().message.find("no gyro x column") != std::string::npos);
    CHECK_FALSE(parse_csv_recording("t,gx,gy,gz\n0,1,2,3\n").ok());  // one sample only
    auto missing = read_csv_recording("/nonexistent/file.csv");
    REQUIRE_FALSE(missing.ok());
    CHECK(missing.error().message.find("/nonexistent/file.csv") != std::string::npos);
}

TEST_CASE("recordings round-trip with their truth columns", "[csv]") {
    test::TempDir dir;
    std::vector<ImuSample> s(3);
    std::vector<Vec3> bias(3, Vec3(0.01, -0.02, 0.03));
    std::vector<unsigned char> moving = {0, 1, 0};
    for (int i = 0; i < 3; ++i) {
        s[size_t(i)].t_ns = i * 5000000;
        s[size_t(i)].gyro_rad_s = Vec3(0.1 * i, 0.2, -0.3);
        s[size_t(i)].has_accel = true;
        s[size_t(i)].accel_m_s2 = Vec3(0, 0, 9.8);
    }
    REQUIRE(write_csv_recording(dir / "r.csv", s, &bias, &moving).ok());
    auto r = read_csv_recording(dir / "r.csv");
    REQUIRE(r.ok());
    REQUIRE(r->samples.size() == 3);
    CHECK(r->samples[2].gyro_rad_s.x() == Approx(0.2));
    REQUIRE(r->true_bias_rad_s.size() == 3);
    CHECK(r->true_bias_rad_s[1].y() == Approx(-0.02));
    CHECK(r->true_moving[1] == 1);
}

TEST_CASE("the six Xsens DOT recordings import, reporting skipped rows", "[csv][data]") {
    const std::string dir = test::shared_data_dir() + "/xsens-dot";
    if (!std::filesystem::exists(dir)) test::skip("no real recordings at " + dir + " (set GYROD_DATA_DIR)");
    size_t nonfinite = 0;
    for (int i = 1; i <= 6; ++i) {
        const std::string path = dir + "/x_stat_" + std::to_string(i) + ".csv";
        auto r = read_csv_recording(path);
        INFO(path);
        REQUIRE(r.ok());
        CHECK(r->format == "xsens-dot");
        CHECK(r->report.skipped_zero_start == 1);
        CHECK(r->rate_hz == Approx(120.0).epsilon(0.02));
        CHECK(r->samples.size() > 12000);
        nonfinite += r->report.skipped_nonfinite;
        // Turn-on biases are large (0.3..3 deg/s) but finite and sane.
        Vec3 mean = Vec3::Zero();
        for (const auto& s : r->samples) mean += s.gyro_rad_s;
        mean /= double(r->samples.size());
        CHECK(mean.norm() < 0.1);
        CHECK(mean.norm() > 0.001);
    }
    CHECK(nonfinite >= 1);  // x_stat_1.csv line 13003
}

TEST_CASE("the data-dependent test skips cleanly when the folder is absent", "[csv][data]") {
    // Run the skip path in a child so this process can check its exit code and output.
    test::TempDir dir;
    const pid_t pid = ::fork();
    if (pid == 0) {
        ::setenv("GYROD_DATA_DIR", (dir / "absent").c_str(), 1);
        FILE* f = std::freopen((dir / "out").c_str(), "w", stdout);
        (void)f;
        const std::string d = test::shared_data_dir() + "/xsens-dot";
        if (!std::filesystem::exists(d)) test::skip("no real recordings at " + d);
        std::_Exit(0);
    }
    int st = 0;
    ::waitpid(pid, &st, 0);
    REQUIRE(WIFEXITED(st));
    CHECK(WEXITSTATUS(st) == 77);
    CHECK(test::read_file(dir / "out").find("SKIPPED: no real recordings") != std::string::npos);
}

namespace {
std::string rows_csv(const std::vector<double>& times, double gyro = 0.01) {
    std::string s = "t_s,gyro_x (rad/s),gyro_y (rad/s),gyro_z (rad/s)\n";
    for (double t : times) s += std::to_string(t) + "," + std::to_string(gyro) + ",0,0\n";
    return s;
}
std::vector<double> steady(double t0, int n, double dt = 0.005) {
    std::vector<double> t;
    for (int i = 0; i < n; ++i) t.push_back(t0 + i * dt);
    return t;
}
}  // namespace

TEST_CASE("recordings: rows back in time or far ahead are skipped and counted, the rest plays on", "[csv][time]") {
    std::vector<double> t = steady(0, 100);
    t.insert(t.begin() + 50, 0.1);  // back
    t.insert(t.begin() + 70, 1e6);  // a far-future row
    auto r = parse_csv_recording(rows_csv(t), {});
    REQUIRE(r.ok());
    CHECK(r->report.skipped_time == 2);
    CHECK(r->samples.size() == 100);
    for (size_t i = 1; i < r->samples.size(); ++i) REQUIRE(r->samples[i].t_ns > r->samples[i - 1].t_ns);
    CHECK(r->rate_hz == Approx(200).epsilon(0.01));
}

TEST_CASE("recordings: a spliced file's second time base is adopted and follows on", "[csv][time]") {
    std::vector<double> t = steady(1000, 100);
    const std::vector<double> second = steady(0, 100);
    t.insert(t.end(), second.begin(), second.end());
    auto r = parse_csv_recording(rows_csv(t), {});
    REQUIRE(r.ok());
    CHECK(r->report.skipped_time == 4);  // until 5 agree
    REQUIRE(r->samples.size() == 196);
    for (size_t i = 1; i < r->samples.size(); ++i) {
        INFO(i);
        REQUIRE(r->samples[i].t_ns > r->samples[i - 1].t_ns);
        REQUIRE(r->samples[i].t_ns - r->samples[i - 1].t_ns <= 5000000 + 1000);
    }
}

TEST_CASE("recordings: absurd rates, row counts and times are refused with a clear error", "[csv][time]") {
    auto r = parse_csv_recording(rows_csv(steady(0, 10, 1e-7)), {});  // 10 MHz
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().message.find("outside 1..100000 Hz") != std::string::npos);
    r = parse_csv_recording(rows_csv(steady(0, 10, 100)), {});  // 0.01 Hz: every step a leap
    REQUIRE_FALSE(r.ok());
    r = parse_csv_recording(rows_csv({0, 0.005, 1e300, 0.01, 0.015}), {});
    REQUIRE(r.ok());
    CHECK(r->report.skipped_malformed == 1);
    CHECK(r->samples.size() == 4);
}
