// The CNN on the real Xsens DOT recordings, leave-one-recording-out for the
// real part of training (reduced budget). Slow: run by the release pass only.
#include <catch2/catch.hpp>
#include <filesystem>
#include <sstream>

#include "support/test_support.h"

// The fixed gate keeps the CNN out of clean windows, so it is the mean there
// exactly; it differs only on the few windows with a glitch sample.
TEST_CASE("leave-one-recording-out on the Xsens DOT data: CNN RMSE(T) <= 1.005x the mean's", "[data][cnn][slow]") {
    const std::string dir = gyrod::test::shared_data_dir() + "/xsens-dot";
    if (!std::filesystem::exists(dir)) gyrod::test::skip("no real recordings at " + dir + " (set GYROD_DATA_DIR)");
    gyrod::test::TempDir tmp;
    std::vector<std::string> argv = {std::string(GYROD_TOOLS_DIR) + "/gyro-train",
                                     "--loo",
                                     "-q",
                                     "--sim-windows",
                                     "3000",
                                     "--real-copies",
                                     "4",
                                     "--real"};
    for (int i = 1; i <= 6; ++i) argv.push_back(dir + "/x_stat_" + std::to_string(i) + ".csv");
    {
        gyrod::test::Process p(argv, tmp / "out");
        for (int i = 0; i < 6000 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
        REQUIRE(p.stop() == 0);
    }
    const std::string out = gyrod::test::read_file(tmp / "out");
    INFO(out);
    std::istringstream in(out);
    std::string line;
    int rows = 0;
    while (std::getline(in, line)) {
        double t, cnn, mean, ratio;
        size_t windows;
        if (std::sscanf(line.c_str(), "%lf %lf %lf %lf %zu", &t, &cnn, &mean, &ratio, &windows) == 5) {
            INFO("T " << t);
            CHECK(ratio <= 1.005);
            ++rows;
        }
    }
    CHECK(rows == 4);
}
