// Classical estimators and the Kalman prior on simulated boots, fixed seeds.
#include <catch2/catch.hpp>
#include <cmath>

#include "drivers/sim_source.h"
#include "model/calibrator.h"
#include "model/estimators.h"
#include "model/lab/allan.h"
#include "model/lab/evaluation.h"
#include "support/sim_boots.h"
#include "support/test_support.h"

using namespace gyrod;

namespace {
SimConfig white_device(uint64_t seed, double repeat) {
    SimConfig c;
    c.seed = seed;
    c.rate_hz = 200;
    c.error.arw_rad_s_sqrt_hz = 1e-3;  // 1 s mean error = 1e-3 rad/s per axis
    c.error.bias_instability_rad_s = 0;
    c.error.rrw_rad_s_sqrt_s = 0;
    c.error.turn_on_repeatability_rad_s = repeat;
    return c;
}

}  // namespace

TEST_CASE("the mean's RMSE on white noise is within 10 % of sigma/sqrt(n)", "[sim][estimation]") {
    auto recs = simulate_boots(white_device(31, 5e-3), 20, 30);
    EvalOptions o;
    o.windows_s = {1, 3, 6};
    o.methods = {"mean"};
    auto r = evaluate(recs, o);
    REQUIRE(r.ok());
    for (double t : o.windows_s) {
        const double expect_mrad = std::sqrt(3.0) * 1e-3 / std::sqrt(t) * 1e3;  // norm over 3 axes
        const auto& cell = r->protocols.at("all").at("mean").at(window_key(t));
        INFO("T " << t << " windows " << cell.windows);
        CHECK(cell.rmse_mrad_s == Approx(expect_mrad).epsilon(0.10));
    }
}

TEST_CASE("gyro-eval's coverage names the axis the sigma covers worst, and scores the others apart",
          "[sim][estimation][sigma]") {
    // Four boots of a white device; the third boot's y label is 20 mrad/s
    // off, as a walking axis's whole mean is off the bias of its windows.
    auto recs = simulate_boots(white_device(34, 1e-4), 4, 30);
    REQUIRE(recs.size() == 4);
    REQUIRE(recs[2].label_rad_s);
    recs[2].label_rad_s->y() += 20e-3;
    EvalOptions o;
    o.windows_s = {1, 3};
    o.methods = {"kalman"};
    auto r = evaluate(recs, o);
    REQUIRE(r.ok());
    for (double t : o.windows_s) {
        const auto& cell = r->protocols.at("all").at("kalman").at(window_key(t));
        INFO("T " << t << ": within 3 sigma " << *cell.within_3sigma << ", others " << *cell.others_within_3sigma);
        REQUIRE(cell.worst_axis);
        CHECK(cell.worst_axis->recording == 2);
        CHECK(cell.worst_axis->axis == 1);
        CHECK(cell.worst_axis->within_3sigma == 0.0);
        CHECK(*cell.within_3sigma < 0.95);  // one axis of twelve never covered
        CHECK(*cell.others_within_3sigma >= 0.98);
        CHECK(*cell.others_within_1sigma >= 0.55);
    }
}

TEST_CASE("kalman with >= 3 boots of history reaches a 60 s mean's RMSE within 1.25x at T = 1 s", "[sim][estimation]") {
    // Repeatability = a tenth of the 1 s mean error.
    auto recs = simulate_boots(white_device(32, 1e-4), test::sweep_size(40), 61);
    EvalOptions o;
    o.windows_s = {1, 60};
    o.methods = {"mean", "kalman"};
    o.prior_boots = 8;
    o.min_prior_boots = 3;  // score only boots with at least 3 earlier ones
    auto r = evaluate(recs, o);
    REQUIRE(r.ok());
    const double kalman_1 = r->protocols.at("power-up").at("kalman").at("1").rmse_mrad_s;
    const double mean_60 = r->protocols.at("power-up").at("mean").at("60").rmse_mrad_s;
    std::printf("kalman T=1 %.4f, mean T=60 %.4f mrad/s\n", kalman_1, mean_60);
    if (!test::judges_sweep()) return;
    CHECK(kalman_1 <= 1.25 * mean_60);
    // And the prior is what earns it: the mean alone at T = 1 s is far worse.
    CHECK(r->protocols.at("power-up").at("mean").at("1").rmse_mrad_s > 3 * mean_60);
}

// kalman is what gyrod serves (its Calibrator from power-up). On clean white
// noise it pays for modelling a power-on transient that a device without a
// history may have: 4.4 % at most here, 0 with --transient-sigmas 0; the
// device's own boots then teach it how much to expect.
TEST_CASE("kalman with a useless prior is never worse than the mean by more than 5 %", "[sim][estimation]") {
    for (double repeat : {0.0, 0.02}) {  // no history at all; history with a huge spread
        auto recs = simulate_boots(white_device(33, repeat), 20, 20);
        EvalOptions o;
        o.windows_s = {1, 3, 6, 10};
        o.methods = {"mean", "kalman"};
        o.prior_boots = repeat > 0 ? 5 : 0;
        auto r = evaluate(recs, o);
        REQUIRE(r.ok());
        for (const char* proto : {"all", "power-up"})
            for (double t : o.windows_s) {
                INFO(proto << " T " << t << " repeat " << repeat);
                CHECK(r->protocols.at(proto).at("kalman").at(window_key(t)).gamma_pct <= 105.0);
            }
    }
}

TEST_CASE("the robust estimator halves the mean's RMSE on windows with one tap", "[sim][estimation]") {
    SimConfig c = white_device(34, 5e-3);
    double se_mean = 0, se_huber = 0, se_median = 0;
    std::vector<double> scratch;
    const int runs = 60;
    for (int b = 0; b < runs; ++b) {
        c.boot = uint32_t(b);
        // A tap somewhere in a 3 s window: 50 ms half-sine of 2 rad/s peak.
        const double at = 0.5 + 2.0 * double(b) / runs;
        auto sc = parse_scenario("still:" + std::to_string(at) + "+tap:0.05:2:x+still:1e9");
        REQUIRE(sc.ok());
        c.scenario = *sc;
        GyroSimulator sim(c);
        std::vector<Vec3> w(600);
        ImuSample s;
        SimTruth t;
        for (auto& g : w) {
            sim.next(s, t);
            g = s.gyro_rad_s;
        }
        se_mean += (estimate_mean(w).bias_rad_s - t.bias_rad_s).squaredNorm();
        se_huber += (estimate_huber(w, scratch).bias_rad_s - t.bias_rad_s).squaredNorm();
        se_median += (estimate_median(w, scratch).bias_rad_s - t.bias_rad_s).squaredNorm();
    }
    const double rm = std::sqrt(se_mean / runs), rh = std::sqrt(se_huber / runs), rmed = std::sqrt(se_median / runs);
    INFO("mean " << rm * 1e3 << " huber " << rh * 1e3 << " median " << rmed * 1e3 << " mrad/s");
    CHECK(rh <= 0.5 * rm);
    CHECK(rmed <= 0.5 * rm);
}

TEST_CASE("gyro-allan's fit recovers the simulator's N within 10 % and B within 25 %", "[sim][allan]") {
    SimConfig c;
    c.seed = 35;
    c.rate_hz = 50;
    c.error.arw_rad_s_sqrt_hz = 3e-4;
    c.error.bias_instability_rad_s = 3e-4;
    c.error.rrw_rad_s_sqrt_s = 0;
    GyroSimulator sim(c);
    std::vector<Vec3> v(size_t(5000 * c.rate_hz));
    ImuSample s;
    SimTruth t;
    for (auto& g : v) {
        sim.next(s, t);
        g = s.gyro_rad_s;
    }
    const NoiseFit fit = fit_noise_terms(allan_deviation(v, c.rate_hz));
    for (int a = 0; a < 3; ++a) {
        INFO("axis " << a);
        CHECK(fit.arw_rad_s_sqrt_hz[a] == Approx(3e-4).epsilon(0.10));
        CHECK(fit.bias_instability_rad_s[a] == Approx(3e-4).epsilon(0.25));
    }
}

TEST_CASE("heading drift: the corrected rate integrated over the horizon after each window", "[sim][estimation]") {
    // 1 s at bias b, then b + d for 70 s: the 1 s mean is b, and the 60 s after
    // it integrate d * 60 s; noise-free, so that is the whole drift.
    EvalRecording r;
    r.rate_hz = 100;
    const Vec3 b(0.01, -0.02, 0.005), d(1e-3, 0, 0);
    for (int i = 0; i < 100; ++i) r.gyro_rad_s.push_back(b);
    for (int i = 0; i < 7000; ++i) r.gyro_rad_s.push_back(b + d);
    r.label_rad_s = b;
    EvalOptions opt;
    opt.windows_s = {1};
    opt.methods = {"mean"};
    auto res = evaluate({r}, opt);
    REQUIRE(res.ok());
    const EvalCell& first = res->protocols["power-up"]["mean"]["1"];
    REQUIRE(first.drift_deg);
    CHECK(*first.drift_deg == Approx(1e-3 * 60 * 180 / M_PI).epsilon(1e-6));
    CHECK(first.drift_windows == 1);
    // Windows without 60 s after them are not scored for drift.
    const EvalCell& all = res->protocols["all"]["mean"]["1"];
    CHECK(all.windows == 71);
    CHECK(all.drift_windows == 11);  // windows starting at 0..10 s
    opt.drift_horizon_s = 0;
    res = evaluate({r}, opt);
    CHECK_FALSE(res->protocols["power-up"]["mean"]["1"].drift_deg);
}

TEST_CASE("an array of simulated gyros: weights follow the noise, and the error falls as sqrt(N)",
          "[sim][estimation][array]") {
    // Six members of one boot, white noise only, one of them twice as noisy.
    std::vector<EvalRecording> members;
    for (int m = 0; m < 6; ++m) {
        SimConfig c = white_device(60 + uint64_t(m), 5e-3);
        if (m == 5) c.error.arw_rad_s_sqrt_hz = 2e-3;
        auto boot = simulate_boots(c, 1, 120);
        members.push_back(std::move(boot[0]));
    }
    auto aligned = align_array(members);
    REQUIRE(aligned.ok());
    REQUIRE(aligned->weights.size() == 6);
    // Inverse variance: the noisy one has a quarter of a quiet one's weight.
    CHECK(aligned->weights[5] / aligned->weights[0] == Approx(0.25).epsilon(0.1));
    double sum = 0;
    for (double w : aligned->weights) sum += w;
    CHECK(sum == Approx(1.0));

    EvalOptions o;
    o.windows_s = {1, 3};
    o.methods = {"mean", "median"};
    auto single = evaluate(aligned->members, o);
    auto array = evaluate_array(*aligned, o);
    REQUIRE(single.ok());
    REQUIRE(array.ok());
    // The quiet five alone would give 1/sqrt(5.25) of one quiet member's error.
    const double quiet_1s = std::sqrt(3.0) * 1e-3 * 1e3;  // mrad/s, norm over three axes
    const auto& arr = array->protocols.at("all").at("mean").at("1");
    CHECK(arr.windows == 120);
    CHECK(arr.rmse_mrad_s == Approx(quiet_1s / std::sqrt(5.25)).epsilon(0.15));
    CHECK(arr.rmse_mrad_s < 0.5 * single->protocols.at("all").at("mean").at("1").rmse_mrad_s);
    REQUIRE(arr.drift_deg);
    CHECK(*arr.drift_deg < *single->protocols.at("all").at("mean").at("1").drift_deg);
    CHECK(array->protocols.at("all").count("median") == 1);
}

TEST_CASE("array members at other rates are block-averaged onto the slowest, and bad arrays are refused",
          "[sim][estimation][array]") {
    EvalRecording fast, slow;
    fast.rate_hz = 200;
    slow.rate_hz = 100;
    for (int i = 0; i < 2000; ++i)
        fast.gyro_rad_s.push_back(Vec3(i % 2 ? 0.02 : 0.0, 0.001 * (i / 2), 0.001 * (i % 5)));
    for (int i = 0; i < 900; ++i) slow.gyro_rad_s.push_back(Vec3(0.01, 0.001 * i, i % 3));
    auto a = align_array({fast, slow});
    REQUIRE(a.ok());
    CHECK(a->rate_hz == 100);
    REQUIRE(a->members[0].gyro_rad_s.size() == 900);         // the shorter one's 9 s
    CHECK(a->members[0].gyro_rad_s[7].x() == Approx(0.01));  // each pair once: (0 + 0.02) / 2
    CHECK(a->members[0].gyro_rad_s[7].y() == Approx(0.007));
    CHECK(a->members[1].gyro_rad_s[7] == slow.gyro_rad_s[7]);  // the slowest keeps its samples

    CHECK_FALSE(align_array({fast}));  // one is not an array
    EvalRecording stuck = slow;
    for (auto& g : stuck.gyro_rad_s) g = Vec3(0.01, 0.01, 0.01);
    auto refused = align_array({slow, stuck});
    REQUIRE_FALSE(refused);
    CHECK(refused.error().message.find("no noise") != std::string::npos);
    EvalOptions o;
    o.prior_boots = 2;
    CHECK_FALSE(evaluate_array(*a, o));
}

TEST_CASE("time to calibrated: a good prior does not wait for the window a plain mean needs", "[sim][estimation]") {
    // The rule: calibrated once calib-window (1 s) of still data is in, or
    // earlier, after min_calib_s (0.25 s), once the sigma of what is committed
    // is what that window's mean alone would reach.
    double good_s = 0, none_s = 0;
    for (const double repeat : {1e-4, 0.0}) {
        auto recs = simulate_boots(white_device(35, repeat), 12, 10);
        EvalOptions o;
        o.windows_s = {1};
        o.methods = {"mean", "kalman"};
        o.prior_boots = repeat > 0 ? 8 : 0;
        o.min_prior_boots = repeat > 0 ? 3 : 0;
        auto r = evaluate(recs, o);
        REQUIRE(r.ok());
        const CalibratedTime& t = r->time_to_calibrated.at("kalman");
        CHECK(t.calibrated == t.boots);
        (repeat > 0 ? good_s : none_s) = t.mean_s;
    }
    INFO("good prior " << good_s << " s, none " << none_s << " s");
    CHECK(good_s < 0.6);
    CHECK(none_s <= 1.3);  // the window and one block's wait: the detector's latency costs nothing at power-up
}

// Within a window whose every sample shakes, gyrod's detector never says
// still and gyrod serves the prior alone (sigma 50 mrad/s): no estimate to
// score. Scored anyway, 5 such windows of 1443 (a vibration, a glitch
// sample) made kalman's 0.5 s RMSE on the real x_stat recordings 9.2x the
// mean's; now they are counted and left out of every method's score, so
// gamma compares like with like.
TEST_CASE("windows in which gyrod never sees still are counted and left out of every method's score",
          "[sim][estimation]") {
    auto recs = simulate_boots(white_device(35, 5e-3), 2, 30);
    REQUIRE(recs.size() == 2);
    // Boot 0 shakes (20 Hz, 0.5 rad/s on x) through 4-6 s and 10-12 s: windows 2 and 5 of 2 s.
    auto& g = recs[0].gyro_rad_s;
    const double hz = recs[0].rate_hz;
    for (double from : {4.0, 10.0})
        for (size_t i = size_t(from * hz); i < size_t((from + 2) * hz); ++i)
            g[i].x() += 0.5 * std::sin(2 * M_PI * 20 * double(i) / hz);
    EvalOptions o;
    o.windows_s = {2};
    o.methods = {"mean", "kalman"};
    auto r = evaluate(recs, o);
    REQUIRE(r.ok());
    const auto& mean = r->protocols.at("all").at("mean").at("2");
    const auto& kalman = r->protocols.at("all").at("kalman").at("2");
    CHECK(mean.windows_without_still == 2);
    CHECK(kalman.windows_without_still == 2);
    CHECK(mean.windows == 2 * 15 - 2);
    CHECK(kalman.windows == mean.windows);
    // What is left is white noise: both near sqrt(3) * 1e-3 / sqrt(2) rad/s, kalman not thrown by a prior of 0.
    CHECK(mean.rmse_mrad_s == Approx(std::sqrt(3.0) / std::sqrt(2.0)).epsilon(0.25));
    CHECK(kalman.gamma_pct < 110);
    // The power-up windows are still: nothing left out there.
    CHECK(r->protocols.at("power-up").at("kalman").at("2").windows_without_still == 0);
    // Scoring the mean alone leaves nothing out: it estimates whatever it is given.
    o.methods = {"mean"};
    auto alone = evaluate(recs, o);
    REQUIRE(alone.ok());
    CHECK(alone->protocols.at("all").at("mean").at("2").windows_without_still == 0);
    CHECK(alone->protocols.at("all").at("mean").at("2").windows == 2 * 15);
}
