// The persistence policy: when a device's calibration is written, and how
// this boot enters the history.
#include <catch2/catch.hpp>

#include "daemon/calibration_record.h"

using namespace gyrod;

namespace {
BootCalibration boot(CalState state, uint64_t updates, double bias_x) {
    BootCalibration b;
    b.estimate.state = state;
    b.estimate.updates = updates;
    b.estimate.bias_rad_s = Vec3(bias_x, 0, 0);
    b.estimate.method = BiasMethod::Mean;
    b.sigma_now_rad_s = Vec3::Constant(1e-4);
    b.unix_s = 1.7e9;
    return b;
}
}  // namespace

TEST_CASE("calibration record: nothing is written before this boot has learned something", "[record]") {
    CalibrationRecord r("dev", 32);
    CHECK(r.due(0, 60) == nullptr);
    CHECK_FALSE(r.next_state(boot(CalState::Prior, 0, 0.01), 0));
}

TEST_CASE("calibration record: the first calibration appends one history entry, later writes replace it", "[record]") {
    CalibrationRecord r("dev", 3);
    DeviceState stored;
    stored.device_id = "dev";
    for (int i = 0; i < 3; ++i)
        stored.history.push_back({Vec3(0.001 * i, 0, 0), Vec3::Constant(1e-4), 0, false, 1e9, 1});
    r.restore(stored);
    REQUIRE(r.prior({}, 0).valid);
    r.on_update(boot(CalState::Calibrated, 4, 0.02).estimate, false);
    REQUIRE(r.due(0, 60) != nullptr);
    CHECK(std::string(r.due(0, 60)) == "calibrated");
    auto first = r.next_state(boot(CalState::Calibrated, 4, 0.02), 1'000'000'000);
    REQUIRE(first);
    REQUIRE(first->history.size() == 3);  // oldest dropped: history_boots = 3
    CHECK(first->history.back().bias_rad_s.x() == 0.02);
    CHECK(first->history.front().bias_rad_s.x() == 0.001);
    CHECK(r.due(2'000'000'000, 60) == nullptr);
    CHECK(std::string(r.due(62'000'000'000, 60)) == "periodic");
    auto later = r.next_state(boot(CalState::Tracking, 9, 0.021), 62'000'000'000);
    REQUIRE(later);
    CHECK(later->history.size() == 3);
    CHECK(later->history.back().bias_rad_s.x() == 0.021);  // replaced, not appended
    CHECK(later->bias_rad_s.x() == 0.021);
    r.on_update(boot(CalState::Tracking, 9, 0.021).estimate, /*calibration_done=*/true);
    CHECK(std::string(r.due(63'000'000'000, 60)) == "calibrated");
}

TEST_CASE("calibration record: measurements without a calibration update the state but not the history", "[record]") {
    CalibrationRecord r("dev", 32);
    auto s = r.next_state(boot(CalState::Calibrating, 2, 0.01), 0);
    REQUIRE(s);
    CHECK(s->history.empty());
    CHECK(s->device_id == "dev");
    CHECK(s->bias_rad_s.x() == 0.01);
}
