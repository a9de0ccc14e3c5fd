// gyro-bench asserts nothing about speed (its numbers are for people), but it
// must keep measuring: every case runs and reports a figure.
#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "support/gyrod_fixture.h"

using namespace gyrod;

TEST_CASE("gyro-bench runs every case and reports every figure", "[bench]") {
    test::TempDir dir;
    test::Process bench({std::string(GYROD_TOOLS_DIR) + "/gyro-bench", "--gyrod", GYROD_BIN, "--seconds", "0.5",
                         "--latency-rounds", "2", "--json"},
                        dir / "out");
    for (int i = 0; i < 2400 && bench.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    REQUIRE(bench.stop() == 0);
    const std::string text = test::read_file(dir / "out");
    INFO(text);
    const auto j = nlohmann::json::parse(text, nullptr, false);
    REQUIRE(j.is_object());
    for (const char* who : {"gyrod", "relay"})
        for (const char* p : {"p50", "p99", "p99.9"}) CHECK(j["latency_us"][who][p].get<double>() > 0);
    CHECK(j["p99_ratio"].get<double>() > 0);
    CHECK(j["p99_ratio_rounds"].size() == 2);  // one ratio per round, their median the headline
    CHECK(j["p99_ratio_range"][0].get<double>() <= j["p99_ratio"].get<double>());
    CHECK(j["p99_ratio"].get<double>() <= j["p99_ratio_range"][1].get<double>());
    for (const char* f : {"json", "binary"})
        for (const char* n : {"1", "16", "64"}) CHECK(j["samples_per_s"][f].value(n, 0.0) > 0);
    std::vector<std::string> cases = {"200hz_4clients", "1000hz_4clients", "1000hz_fifo20_4clients",
                                      "relay_1000hz_4clients"};
    // The fake IIO device needs root and a private mount namespace; without
    // them gyro-bench says so and skips those cases.
    if (j.contains("skipped")) WARN("gyro-bench skipped: " << j["skipped"].dump());
    if (!j.contains("skipped")) {
        cases.push_back("iio_1000hz_buffer20ms_4clients");
        cases.push_back("iio_1000hz_buffer1ms_4clients");
    }
    for (const auto& k : cases) {
        INFO(k);
        CHECK(j["cpu_pct"].value(k, 0.0) > 0);
        if (k.rfind("relay", 0) != 0) CHECK(j["rss_mib"].value(k, 0.0) > 0);
    }
}
