// System tier, gyro-eval on the real Xsens DOT recordings: the array of six as
// one virtual gyro against a single IMU, through the real binary and its JSON;
// and what its prior options do to the boots it scores.
#include <catch2/catch.hpp>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <utility>

#include "support/gyrod_fixture.h"

using namespace gyrod;

TEST_CASE("gyro-eval --array on x_stat_1..6: the virtual gyro's error and drift are at most 0.45x a single IMU's",
          "[system][eval][data]") {
    const std::string dir = test::shared_data_dir() + "/xsens-dot";
    if (!std::filesystem::exists(dir)) test::skip("no real recordings at " + dir + " (set GYROD_DATA_DIR)");
    test::TempDir tmp;
    std::vector<std::string> argv = {std::string(GYROD_TOOLS_DIR) + "/gyro-eval", "--array"};
    for (int i = 1; i <= 6; ++i) argv.push_back(dir + "/x_stat_" + std::to_string(i) + ".csv");
    argv.insert(argv.end(), {"--methods", "mean,median,kalman", "--json"});
    REQUIRE(test::run_tool(argv, tmp / "out", 120) == 0);
    const std::string text = test::read_file(tmp / "out");
    const auto at = text.find("\n{");  // after the per-file import lines on stderr
    REQUIRE(at != std::string::npos);
    const auto j = nlohmann::json::parse(text.substr(at + 1));
    REQUIRE(j["array"]["members"] == 6);
    double weights = 0;
    for (const auto& w : j["array"]["weights"]) weights += w.get<double>();
    CHECK(weights == Approx(1.0));
    for (const char* t : {"1", "3", "6", "10"}) {
        const auto& arr = j["protocols"]["all"]["mean"][t];
        const auto& one = j["array"]["single"]["all"]["mean"][t];
        const double ratio = arr["rmse_mrad_s"].get<double>() / one["rmse_mrad_s"].get<double>();
        const double drift = arr["drift_deg"].get<double>() / one["drift_deg"].get<double>();
        INFO("T " << t << " s: RMSE ratio " << ratio << ", drift ratio " << drift);
        CHECK(ratio <= 0.45);
        CHECK(drift <= 0.45);
        CHECK(ratio > 0.25);  // about 1/sqrt(6) = 0.41: not a scoring mistake either way
        // Every window is scored or counted as one without still data: for the
        // array, a window where any member's detector never saw still.
        const auto all_windows = [](const nlohmann::json& c) {
            return c["windows"].get<size_t>() + c["windows_without_still"].get<size_t>();
        };
        CHECK(all_windows(arr) * 6 == all_windows(one));
        CHECK(arr["windows_without_still"].get<size_t>() <= one["windows_without_still"].get<size_t>());
    }
    // Every method is scored for the array, in the single run's schema.
    CHECK(j["protocols"]["power-up"]["kalman"]["1"].contains("gamma_pct"));
    CHECK(j["time_to_calibrated"]["kalman"]["calibrated"].get<int>() > 0);  // from power-up to calibrated
    CHECK(j["time_to_calibrated"]["kalman"]["mean_s"].get<double>() > 0);
    // The served sigma's coverage, for a single IMU: the array's virtual gyro has none.
    CHECK(j["array"]["single"]["all"]["kalman"]["1"]["within_1sigma"].is_number());
    CHECK(j["protocols"]["all"]["kalman"]["1"]["within_1sigma"].is_null());
}

TEST_CASE("gyro-eval --bias-instability-from-others on x_stat_1..6: each IMU told the others' B, its sigma covers",
          "[system][eval][data]") {
    const std::string dir = test::shared_data_dir() + "/xsens-dot";
    if (!std::filesystem::exists(dir)) test::skip("no real recordings at " + dir + " (set GYROD_DATA_DIR)");
    test::TempDir tmp;
    std::vector<std::string> argv = {std::string(GYROD_TOOLS_DIR) + "/gyro-eval"};
    for (int i = 1; i <= 6; ++i) argv.push_back(dir + "/x_stat_" + std::to_string(i) + ".csv");
    // One recording has no others to learn from.
    CHECK(test::run_tool({argv[0], argv[1], "--bias-instability-from-others"}, tmp / "one", 60) == 2);
    CHECK(test::read_file(tmp / "one").find("two or more recordings") != std::string::npos);
    argv.insert(argv.end(),
                {"--methods", "mean,kalman", "--windows", "1,3,10,60", "--bias-instability-from-others", "--json"});
    REQUIRE(test::run_tool(argv, tmp / "out", 120) == 0);
    const std::string text = test::read_file(tmp / "out");
    // The Xsens DOTs' B, about 6.7e-5 rad/s, twice the 3e-5 assumed without it.
    size_t told = 0;
    for (size_t at = text.find("B from the other 5 recordings: "); at != std::string::npos;
         at = text.find("B from the other 5 recordings: ", at + 1), ++told) {
        const double b = std::stod(text.substr(at + 31));
        INFO(text.substr(at, 60));
        CHECK(b > 4e-5);
        CHECK(b < 1.2e-4);
    }
    CHECK(told == 6);
    const auto at = text.find("\n{");
    REQUIRE(at != std::string::npos);
    const auto j = nlohmann::json::parse(text.substr(at + 1));
    // Against each recording's whole mean, from 3 s on (the floor's reach):
    // near the 0.68 of an honest sigma, where the assumed B gave 0.48 to 0.67.
    // A 60 s window is half of its 120 s recording, and the whole mean is
    // the average of it and the other half: the error against it is half
    // the two halves' difference, 1/sqrt(2) of an error against a label of
    // its own, so an honest sigma puts P(|z| < sqrt 2) = 0.84 of those within
    // 1 sigma (36 axis-windows).
    for (const char* t : {"3", "10", "60"}) {
        const auto& c = j["protocols"]["all"]["kalman"][t];
        INFO("T " << t << " s: within 1 sigma " << c["within_1sigma"] << ", 3 sigma " << c["within_3sigma"]);
        CHECK(c["within_1sigma"].get<double>() >= 0.60);
        CHECK(c["within_1sigma"].get<double>() <= (std::string(t) == "60" ? 0.92 : 0.85));
        CHECK(c["within_3sigma"].get<double>() >= 0.94);
    }
    // What is missing of 0.99 within 3 sigma is one axis: x_stat_6's x walks
    // (K 6.2e-5 rad/s/sqrt(s)), and its 10 s means stand up to 0.36 mrad/s
    // from its whole mean, the label. The other 17 axes are covered.
    for (const char* t : {"1", "3", "10"}) {
        const auto& c = j["protocols"]["all"]["kalman"][t];
        INFO("T " << t << " s: " << c.dump());
        REQUIRE(c.contains("worst_axis"));
        CHECK(c["worst_axis"]["recording"] == 5);
        CHECK(c["worst_axis"]["axis"] == "x");
        CHECK(c["worst_axis"]["within_3sigma"].get<double>() < 0.85);
        CHECK(c["others_within_3sigma"].get<double>() >= 0.985);
        CHECK(c["others_within_1sigma"].get<double>() >= 0.60);
        CHECK(c["others_within_1sigma"].get<double>() <= 0.85);
    }
}

TEST_CASE("gyro-eval --repeatability: second boots of a device whose boots agree, told their spread as gyrod is",
          "[system][eval][prior]") {
    // Twenty second boots of one sim device (each scored with the boot
    // before it as its history) whose turn-on spread is 0.1 mrad/s, against
    // the 1 mrad/s/sqrt(Hz) noise. With the assumed 5 mrad/s the one boot
    // before counts for little, and 0.5 s after power-up the bias served is
    // about as far off as the plain mean (2.0 and 2.1 mrad/s RMS); told
    // the spread, as gyrod --repeatability would be, 0.56.
    test::TempDir tmp;
    const std::string eval = std::string(GYROD_TOOLS_DIR) + "/gyro-eval";
    const auto half_second = [&](const std::vector<std::string>& extra) {
        std::vector<std::string> argv = {eval,
                                         "--sim",
                                         "21",
                                         "--sim-seconds",
                                         "10",
                                         "--sim-source",
                                         "sim:seed=5,repeat=1e-4",
                                         "--prior-boots",
                                         "1",
                                         "--min-prior-boots",
                                         "1",
                                         "--methods",
                                         "kalman,mean",
                                         "--windows",
                                         "0.5",
                                         "--json"};
        argv.insert(argv.end(), extra.begin(), extra.end());
        REQUIRE(test::run_tool(argv, tmp / "out", 60) == 0);
        const std::string text = test::read_file(tmp / "out");
        const auto j = nlohmann::json::parse(text.substr(text.find('{')));
        const auto& cells = j["protocols"]["power-up"];
        REQUIRE(cells["kalman"]["0.5"]["windows"] == 20);
        return std::pair{cells["kalman"]["0.5"]["rmse_mrad_s"].get<double>(),
                         cells["mean"]["0.5"]["rmse_mrad_s"].get<double>()};
    };
    const auto [assumed, mean] = half_second({});
    const auto [told, mean_again] = half_second({"--repeatability", "1e-4"});
    INFO("RMS at 0.5 s: " << assumed << " mrad/s with the spread assumed, " << told << " told, the mean " << mean);
    CHECK(mean_again == mean);  // the same boots
    CHECK(assumed > 0.7 * mean);
    CHECK(told < 0.4 * assumed);
    // Without a history there is no spread to assume: said, not ignored.
    CHECK(test::run_tool({eval, "--sim", "3", "--repeatability", "1e-4"}, tmp / "alone", 30) == 2);
    CHECK(test::read_file(tmp / "alone").find("--repeatability takes --prior-boots") != std::string::npos);
    CHECK(test::run_tool({eval, "--sim", "3", "--prior-boots", "1", "--repeatability", "2"}, tmp / "wide", 30) != 0);
}
