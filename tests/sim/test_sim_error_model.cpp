// The simulator against the paper's eq. (1)-(2) and the IEEE-952 terms it claims.
#include <catch2/catch.hpp>
#include <cmath>

#include "model/gyro_sim.h"
#include "model/lab/allan.h"

using namespace gyrod;

namespace {
std::vector<Vec3> record(SimConfig c, double seconds) {
    GyroSimulator sim(c);
    std::vector<Vec3> out(size_t(seconds * c.rate_hz));
    ImuSample s;
    SimTruth t;
    for (auto& v : out) {
        sim.next(s, t);
        v = s.gyro_rad_s;
    }
    return out;
}
double adev_at(const std::vector<AllanPoint>& a, double tau, int axis) {
    const AllanPoint* best = &a.front();
    for (const auto& p : a)
        if (std::abs(std::log(p.tau_s / tau)) < std::abs(std::log(best->tau_s / tau))) best = &p;
    return best->adev_rad_s[axis];
}
}  // namespace

TEST_CASE("Allan deviation at 1 s matches the configured N within 10 %", "[sim][allan]") {
    SimConfig c;
    c.seed = 11;
    c.rate_hz = 100;
    c.error.arw_rad_s_sqrt_hz = 2e-3;
    c.error.bias_instability_rad_s = 5e-5;
    auto a = allan_deviation(record(c, 600), c.rate_hz);
    for (int axis = 0; axis < 3; ++axis) CHECK(adev_at(a, 1.0, axis) == Approx(2e-3).epsilon(0.10));
}

TEST_CASE("the flicker floor matches the configured B within 25 %", "[sim][allan]") {
    SimConfig c;
    c.seed = 12;
    c.rate_hz = 50;
    c.error.arw_rad_s_sqrt_hz = 1e-4;
    c.error.bias_instability_rad_s = 2e-4;
    c.error.rrw_rad_s_sqrt_s = 0;
    auto a = allan_deviation(record(c, 6000), c.rate_hz);
    const NoiseFit fit = fit_noise_terms(a);
    for (int axis = 0; axis < 3; ++axis) {
        INFO("axis " << axis);
        CHECK(fit.bias_instability_rad_s[axis] == Approx(2e-4).epsilon(0.25));
        CHECK(fit.arw_rad_s_sqrt_hz[axis] == Approx(1e-4).epsilon(0.10));
    }
}

TEST_CASE("the per-boot bias spread matches the configured repeatability", "[sim]") {
    SimConfig c;
    c.seed = 5;
    c.error.turn_on_repeatability_rad_s = 3e-3;
    const int boots = 400;
    Vec3 sum = Vec3::Zero(), sumsq = Vec3::Zero();
    Vec3 device_mean = Vec3::Zero();
    for (int b = 0; b < boots; ++b) {
        c.boot = uint32_t(b);
        GyroSimulator sim(c);
        const Vec3 d = sim.turn_on_bias() - sim.device_mean_bias();
        device_mean = sim.device_mean_bias();
        sum += d;
        sumsq += d.cwiseProduct(d);
    }
    const Vec3 sd = (sumsq / boots - (sum / boots).cwiseProduct(sum / boots)).cwiseSqrt();
    for (int a = 0; a < 3; ++a) CHECK(sd[a] == Approx(3e-3).epsilon(0.12));  // 400 draws: ~3.5 % std error
    // Same device and seed: same device mean on every boot; another seed: another device.
    c.boot = 0;
    CHECK(GyroSimulator(c).device_mean_bias() == device_mean);
    c.seed = 6;
    CHECK(GyroSimulator(c).device_mean_bias() != device_mean);
}

TEST_CASE("scale factor and misalignment act as eq. (1)-(2) say", "[sim]") {
    SimConfig c;
    c.seed = 3;
    c.rate_hz = 200;
    c.error.arw_rad_s_sqrt_hz = 1e-4;
    c.error.bias_instability_rad_s = 0;
    c.error.rrw_rad_s_sqrt_s = 0;
    c.error.scale_factor = Vec3(0.01, -0.02, 0.005);
    c.error.misalignment_rad = Vec3(0.001, -0.002, 0.003);
    const Vec3 w(0.5, -1.0, 2.0);
    auto sc = parse_scenario("rotate:20:1:xyz");
    REQUIRE(sc.ok());
    // Replace the axis*rate by an arbitrary vector: rate 1 along w/|w|.
    sc->segments[0].axis = w.normalized();
    sc->segments[0].rate_rad_s = w.norm();
    c.scenario = *sc;
    GyroSimulator sim(c);
    ImuSample s;
    SimTruth t;
    Vec3 mean = Vec3::Zero();
    const int n = 2000;
    for (int i = 0; i < n; ++i) {
        sim.next(s, t);
        mean += s.gyro_rad_s - t.bias_rad_s;
    }
    mean /= n;
    Mat3 ma;
    const Vec3& m = c.error.misalignment_rad;
    ma << 0, -m.z(), m.y(), m.z(), 0, -m.x(), -m.y(), m.x(), 0;
    const Mat3 M = Mat3::Identity() + Mat3(c.error.scale_factor.asDiagonal()) + ma;
    CHECK((sim.gain_matrix() - M).norm() < 1e-15);
    const Vec3 expect = M * w;
    // Noise of the 2000-sample mean is 3.2e-5 per axis; SF errors here are ~1e-2.
    for (int a = 0; a < 3; ++a) CHECK(mean[a] == Approx(expect[a]).margin(2e-4));
    // And the skew part really is skew-symmetric.
    CHECK((ma + ma.transpose()).norm() == 0.0);
}

TEST_CASE("quantization shows as sqrt(3) Q / tau at short tau", "[sim][allan]") {
    SimConfig c;
    c.seed = 4;
    c.rate_hz = 1000;
    c.error.arw_rad_s_sqrt_hz = 1e-5;
    c.error.bias_instability_rad_s = 0;
    c.error.rrw_rad_s_sqrt_s = 0;
    c.error.quantization_rad = 1e-4;
    // A rate that moves the angle a non-commensurate part of a step per sample,
    // so quantization errors decorrelate as the IEEE-952 model assumes.
    auto sc = parse_scenario("rotate:100:0.1237:x");
    REQUIRE(sc.ok());
    c.scenario = *sc;
    auto a = allan_deviation(record(c, 60), c.rate_hz);
    CHECK(adev_at(a, 0.01, 0) == Approx(std::sqrt(3.0) * 1e-4 / 0.01).epsilon(0.25));
}

TEST_CASE("rates from 10 Hz to 8 kHz are accepted, others refused", "[sim]") {
    SimConfig c;
    for (double r : {10.0, 200.0, 8000.0}) {
        c.rate_hz = r;
        CHECK(validate(c).ok());
    }
    c.rate_hz = 9.0;
    CHECK_FALSE(validate(c).ok());
    c.rate_hz = 8001;
    CHECK_FALSE(validate(c).ok());
}
