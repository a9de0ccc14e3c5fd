// Slow tier: SIGKILL of the real gyrod at random moments while it writes
// its state, 200 times.
#include <signal.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "daemon/state_store.h"
#include "model/base/rng.h"
#include "support/gyrod_fixture.h"

using namespace gyrod;

TEST_CASE("SIGKILL of gyrod at random moments during state writes never leaves a bad state file",
          "[system][state][crash][slow]") {
    test::TempDir dir;
    Rng rng(91);
    int killed_after_state = 0;
    const std::string state = dir / "state/sim-sim0-s43.state";
    for (int round = 0; round < 200; ++round) {
        // Writes at every 250 ms tick once calibrated (calibration after ~0.35 s).
        test::Process p({GYROD_BIN, "--socket", dir / "s", "--state-dir", dir / "state", "--source",
                         "sim:seed=43,boot=" + std::to_string(round), "--calib-window", "0.1", "--state-write-interval",
                         "0", "--no-cnn", "--config", "/dev/null"},
                        dir / "log");
        std::this_thread::sleep_for(std::chrono::microseconds(int64_t(rng.uniform(300e3, 1500e3))));
        REQUIRE(p.stop(SIGKILL) == 128 + SIGKILL);
        if (!std::filesystem::exists(state)) continue;
        ++killed_after_state;
        const std::string text = test::read_file(state);
        auto parsed = parse_state(text);
        INFO("round " << round << ": " << (parsed.ok() ? "ok" : parsed.error().message));
        REQUIRE(parsed.ok());  // the old or the new state, never a torn one
        CHECK(parsed->device_id == "sim-sim0-s43");
        CHECK_FALSE(std::filesystem::exists(state + ".corrupt"));
    }
    INFO(killed_after_state << " of 200 kills found a state file");
    CHECK(killed_after_state > 150);
    // And the history accumulated across the killed boots.
    auto st = parse_state(test::read_file(state));
    REQUIRE(st.ok());
    CHECK(st->history.size() > 10);
}
