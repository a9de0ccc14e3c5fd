// The whole model pipeline on the simulated device: source -> calibrator.
#include <catch2/catch.hpp>

#include <cerrno>
#include <filesystem>

#include "drivers/csv_recording.h"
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
        if (r.t_calibrated_s < 0 && cal.estimate().state == CalState::Calibrated)
            r.t_calibrated_s = double(i) / cfg->rate_hz;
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

TEST_CASE("file: replays a recording sample by sample, then reports its end", "[sim][file]") {
    char tmpl[] = "/tmp/gyrod-file-XXXXXX";
    const std::string dir = ::mkdtemp(tmpl);
    SimConfig c;
    c.seed = 9;
    GyroSimulator sim(c);
    std::vector<ImuSample> samples(1000);
    std::vector<Vec3> bias(samples.size());
    std::vector<unsigned char> moving(samples.size(), 0);
    SimTruth t;
    for (size_t i = 0; i < samples.size(); ++i) {
        sim.next(samples[i], t);
        bias[i] = t.bias_rad_s;
    }
    const std::string path = dir + "/rec.csv";
    REQUIRE(write_csv_recording(path, samples, &bias, &moving).ok());

    auto src = make_source("file:" + path + ",speed=0");
    REQUIRE(src.ok());
    REQUIRE((*src)->open().ok());
    CHECK((*src)->device_id() == "file-rec.csv");
    CHECK((*src)->rate_hz() == Approx(200.0));
    std::vector<Sample> buf(64);
    std::vector<Sample> got;
    for (int guard = 0; guard < 1000; ++guard) {
        auto r = (*src)->read(buf);
        if (!r.ok()) {
            CHECK(r.error().code == ENODATA);
            break;
        }
        got.insert(got.end(), buf.begin(), buf.begin() + long(*r));
    }
    REQUIRE(got.size() == samples.size());
    for (size_t i = 0; i < got.size(); ++i) {
        REQUIRE(got[i].seq == i);
        REQUIRE((got[i].gyro_rad_s - samples[i].gyro_rad_s).norm() < 1e-8);
    }
    // Time keeps the recording's spacing, mapped onto the monotonic clock.
    CHECK(got[1].t_ns - got[0].t_ns == samples[1].t_ns - samples[0].t_ns);
    CHECK_FALSE(make_source("file:" + path + ",speed=0,units=furlongs").ok());
    std::filesystem::remove_all(dir);
}
