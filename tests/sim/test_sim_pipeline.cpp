// The whole model pipeline on the simulated device: source -> calibrator.
#include <catch2/catch.hpp>

#include "drivers/sim_source.h"
#include "model/calibrator.h"

using namespace gyrod;

namespace {
struct Run {
    BiasEstimate est;
    Vec3 true_bias;
    double t_calibrated_s = -1;
};

Run run(const std::string& uri_text, double seconds, const BiasPrior& prior = {}) {
    auto uri = SourceUri::parse(uri_text);
    REQUIRE(uri.ok());
    auto cfg = sim_config_from_uri(*uri, nullptr);
    REQUIRE(cfg.ok());
    GyroSimulator sim(*cfg);
    Calibrator cal(CalibratorOptions{}, cfg->rate_hz, prior);
    ImuSample s;
    SimTruth t;
    Run r;
    for (int i = 0; i < int(seconds * cfg->rate_hz); ++i) {
        sim.next(s, t);
        cal.update(s);
        if (r.t_calibrated_s < 0 && cal.estimate().state == CalState::Calibrated) r.t_calibrated_s = double(i) / cfg->rate_hz;
    }
    r.est = cal.estimate();
    r.true_bias = t.bias_rad_s;
    return r;
}
}  // namespace

TEST_CASE("a still boot calibrates within about a second and lands within 3 sigma", "[sim][pipeline]") {
    for (int seed = 1; seed <= 10; ++seed) {
        INFO("seed " << seed);
        const Run r = run("sim:seed=" + std::to_string(seed), 8.0);
        CHECK(r.t_calibrated_s > 0);
        CHECK(r.t_calibrated_s < 1.6);
        CHECK(r.est.state == CalState::Calibrated);
        for (int a = 0; a < 3; ++a) CHECK(std::abs(r.est.bias_rad_s[a] - r.true_bias[a]) < 3 * r.est.sigma_rad_s[a]);
    }
}

TEST_CASE("motion at power-up delays calibration and does not leak into the bias", "[sim][pipeline]") {
    const Run r = run("sim:seed=3,scenario=boot-moving", 10.0);
    CHECK(r.t_calibrated_s > 3.0);  // not before the 3 s rotation ends
    CHECK(r.est.state == CalState::Calibrated);
    for (int a = 0; a < 3; ++a) CHECK(std::abs(r.est.bias_rad_s[a] - r.true_bias[a]) < 3 * r.est.sigma_rad_s[a]);
}

TEST_CASE("a platform that never stops keeps the prior and says so", "[sim][pipeline]") {
    BiasPrior prior;
    prior.valid = true;
    prior.bias_rad_s = Vec3(0.01, 0.02, 0.03);
    prior.sigma_rad_s = Vec3::Constant(5e-3);
    const Run r = run("sim:seed=4,scenario=vib:30:0.3:7:xyz", 20.0, prior);
    CHECK(r.est.state == CalState::WaitingStill);
    CHECK(r.est.method == BiasMethod::Prior);
    CHECK(r.est.bias_rad_s == prior.bias_rad_s);
}

TEST_CASE("non-finite and absurd input is rejected, not absorbed", "[pipeline]") {
    Calibrator cal(CalibratorOptions{}, 200.0);
    ImuSample s;
    s.gyro_rad_s = Vec3(std::nan(""), 0, 0);
    cal.update(s);
    CHECK(cal.estimate().rejected == 1);
    // A still but absurd bias (0.5 rad/s, beyond the 0.2 limit) never becomes the estimate.
    for (int i = 0; i < 2000; ++i) {
        s.t_ns = int64_t(i) * 5000000;
        s.gyro_rad_s = Vec3(0.5 + 1e-3 * ((i * 7919) % 13 - 6), 0, 0);
        cal.update(s);
    }
    CHECK(cal.estimate().bias_rad_s.x() == 0.0);
    CHECK(cal.estimate().rejected > 1);
}
