// The bias instability learned from still data: the Allan sums per level,
// their fit, and what a stretch, a fade and a state file do to them.
#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "model/allan_meter.h"
#include "model/gyro_sim.h"

using namespace gyrod;

namespace {
StillAllanMeter still_minutes(double arw, double b, double minutes, uint64_t seed, double k = 0) {
    SimConfig c;
    c.seed = seed;
    c.rate_hz = 100;
    c.error.arw_rad_s_sqrt_hz = arw;
    c.error.bias_instability_rad_s = b;
    c.error.rrw_rad_s_sqrt_s = k;
    GyroSimulator sim(c);
    StillAllanMeter m(c.rate_hz);
    ImuSample s;
    SimTruth t;
    for (int i = 0; i < int(minutes * 60 * c.rate_hz); ++i) {
        sim.next(s, t);
        m.add(s.gyro_rad_s, true);
    }
    return m;
}
}  // namespace

TEST_CASE("ten still minutes of a device like the Xsens DOT tell its B within 25 %", "[allan]") {
    for (uint64_t seed : {77u, 78u, 79u, 80u, 81u}) {
        const AllanFit f = still_minutes(1.3e-4, 6.7e-5, 10, seed).fit();
        INFO("seed " << seed << ": B " << f.bias_instability_rad_s << ", relative error " << f.relative_error);
        CHECK(f.valid);
        CHECK(f.bias_instability_rad_s == Approx(6.7e-5).epsilon(0.25));
    }
}

TEST_CASE("where white noise hides B, ten minutes tell nothing and the assumed B stands", "[allan]") {
    for (uint64_t seed : {77u, 78u, 79u}) {
        const AllanFit f = still_minutes(1e-3, 3e-5, 10, seed).fit();
        INFO("seed " << seed << ": B " << f.bias_instability_rad_s << ", relative error " << f.relative_error);
        CHECK_FALSE(f.valid);
    }
}

TEST_CASE("ten still minutes of a bias that walks tell its K within 40 %, and without a walk no K", "[allan]") {
    for (uint64_t seed : {77u, 78u, 79u, 80u, 81u}) {
        const AllanFit f = still_minutes(1.3e-4, 6.7e-5, 10, seed, 6e-5).fit();
        INFO("seed " << seed << ": K " << f.rrw_rad_s_sqrt_s << ", relative error " << f.rrw_relative_error);
        CHECK(f.rrw_known(0.5));
        CHECK(f.rrw_rad_s_sqrt_s == Approx(6e-5).epsilon(0.4));
    }
    int spurious = 0;
    for (uint64_t seed : {77u, 78u, 79u, 80u, 81u})
        spurious += still_minutes(1.3e-4, 6.7e-5, 10, seed).fit().rrw_known(0.5);
    CHECK(spurious <= 1);
}

TEST_CASE("each axis's own sums tell a K that one axis alone has", "[allan]") {
    // White noise and flicker on every axis, a walk of K 6e-5 on x alone.
    for (uint64_t seed : {77u, 78u, 79u}) {
        SimConfig c;
        c.seed = seed;
        c.rate_hz = 100;
        c.error.arw_rad_s_sqrt_hz = 1.3e-4;
        c.error.bias_instability_rad_s = 6.7e-5;
        GyroSimulator sim(c);
        StillAllanMeter m(c.rate_hz);
        std::mt19937_64 rng(seed);
        std::normal_distribution<double> normal;
        double walk_x = 0;
        ImuSample s;
        SimTruth t;
        for (int i = 0; i < 10 * 60 * 100; ++i) {
            sim.next(s, t);
            walk_x += 6e-5 * 0.1 * normal(rng);
            s.gyro_rad_s.x() += walk_x;
            m.add(s.gyro_rad_s, true);
        }
        // Each axis's sums add up to the pooled ones.
        for (int j = 0; j < kAllanLevels; ++j)
            CHECK(m.sums().axis_sum_rad2_s2[size_t(j)].sum() / 3 == Approx(m.sums().sum_rad2_s2[size_t(j)]));
        const AllanFit f = m.fit();
        INFO("seed " << seed << ": K^2 per axis " << f.axis_rrw2_rad2_s3.transpose() << " +- "
                     << f.axis_rrw2_sigma_rad2_s3.transpose() << "; pooled K " << f.rrw_rad_s_sqrt_s);
        CHECK(std::sqrt(f.axis_rrw2_rad2_s3.x()) == Approx(6e-5).epsilon(0.4));
        CHECK(f.axis_rrw2_sigma_rad2_s3.x() < 0.5 * f.axis_rrw2_rad2_s3.x());
        for (int a : {1, 2}) CHECK(f.axis_rrw2_rad2_s3[a] + 3 * f.axis_rrw2_sigma_rad2_s3[a] < 0.5 * 3.6e-9);
        // Pooled, x's K is shared out: about sqrt(1/3) of it.
        CHECK(f.rrw_rad_s_sqrt_s < 0.8 * 6e-5);
    }
}

TEST_CASE("a moving sample ends the stretch: no Allan term spans a motion", "[allan]") {
    StillAllanMeter m(100);
    const auto still_s = [&](double s) {
        for (int i = 0; i < int(s * 100); ++i) m.add(Vec3::Constant(1e-3), true);
    };
    still_s(20);
    m.add(Vec3::Constant(1.0), false);
    still_s(20);
    // 1 s clusters: 19 terms at tau 1 s in each 20 s stretch; none at 16 s (it needs 32 s).
    CHECK(m.sums().terms[0] == 38);
    CHECK(m.sums().terms[3] == 2 * (20 - 16 + 1));
    CHECK(m.sums().terms[4] == 0);
    CHECK(m.sums().sum_rad2_s2[0] == 0);  // a constant rate has no Allan variance
    m.add(Vec3(NAN, 0, 0), true);         // not finite: as moving
    still_s(1.5);
    CHECK(m.sums().terms[0] == 38);
}

TEST_CASE("earlier boots' sums count up to a cap, so a device's old data fade", "[allan]") {
    AllanSums history;
    history.terms.fill(1e6);
    history.sum_rad2_s2.fill(1e-3);  // an avar of 1e-9
    history.axes_from_pooled();
    StillAllanMeter m(100, history, 3600);
    CHECK(m.sums().terms[0] == 3600);
    CHECK(m.sums().sum_rad2_s2[0] / m.sums().terms[0] == Approx(1e-9));
    CHECK(m.sums().axis_sum_rad2_s2[0].z() / m.sums().terms[0] == Approx(1e-9));
    for (int i = 0; i < 300 * 100; ++i) m.add(Vec3::Zero(), true);
    CHECK(m.sums().terms[0] == 3600);                              // new terms push old ones out
    CHECK(m.sums().sum_rad2_s2[0] / m.sums().terms[0] < 0.93e-9);  // a still zero rate lowers the mean
    AllanSums bad = history;
    bad.sum_rad2_s2[2] = NAN;
    CHECK_FALSE(bad.plausible());
    AllanSums bad_axis = history;
    bad_axis.axis_sum_rad2_s2[1].y() = -1e-3;
    CHECK_FALSE(bad_axis.plausible());
    CHECK(StillAllanMeter(100, bad).sums().empty());  // implausible history is not taken
}
