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
