// The shipped CNN on simulated boots, fixed seeds.
#include <catch2/catch.hpp>
#include <cmath>

#include "model/calibrator.h"
#include "model/cnn.h"
#include "model/lab/cnn_train.h"
#include "model/lab/evaluation.h"
#include "model/lab/weights_file.h"
#include "support/sim_boots.h"
#include "support/test_support.h"

using namespace gyrod;

namespace {
CnnModel shipped() {
    auto m = load_weights(GYROD_WEIGHTS);
    REQUIRE(m.ok());
    return std::move(*m);
}

std::vector<EvalRecording> boots(const std::string& scenario, uint64_t seed, int n, double seconds) {
    SimConfig c;
    c.seed = seed;
    c.error.bias_instability_rad_s = 0;
    c.error.rrw_rad_s_sqrt_s = 0;
    auto sc = parse_scenario(scenario);
    REQUIRE(sc.ok());
    c.scenario = *sc;
    return simulate_boots(c, n, seconds);
}
}  // namespace

TEST_CASE("the CNN never loses to the mean on white noise (<= 1.001x at every T: the fixed gate)", "[sim][cnn]") {
    CnnModel cnn = shipped();
    EvalOptions o;
    o.methods = {"mean", "cnn"};
    o.cnn = &cnn;
    auto r = evaluate(boots("boot-still", 700, 30, 60), o);
    REQUIRE(r.ok());
    for (double t : o.windows_s) {
        INFO("T " << t);
        CHECK(r->protocols.at("all").at("cnn").at(window_key(t)).gamma_pct <= 100.1);
    }
}

TEST_CASE("the CNN at least halves the mean's RMSE on windows with a tap or a bump", "[sim][cnn]") {
    CnnModel cnn = shipped();
    EvalOptions o;
    o.methods = {"mean", "cnn"};
    o.cnn = &cnn;
    auto taps = evaluate(boots("still:0.6+tap:0.05:3:x+still:1e9", 701, 40, 12), o);
    REQUIRE(taps.ok());
    for (double t : o.windows_s) {
        INFO("tap, T " << t);
        CHECK(taps->protocols.at("power-up").at("cnn").at(window_key(t)).gamma_pct <= 50.0);
    }
    auto bumps = evaluate(boots("still:0.5+rotate:0.25:0.1:y+still:1e9", 702, 40, 12), o);
    REQUIRE(bumps.ok());
    for (double t : o.windows_s) {
        INFO("bump, T " << t);
        CHECK(bumps->protocols.at("power-up").at("cnn").at(window_key(t)).gamma_pct <= 50.0);
    }
}

TEST_CASE("the CNN's sigma is calibrated: 68 % +- 5 % of errors within 1 sigma", "[sim][cnn]") {
    CnnModel cnn = shipped();
    size_t within = 0, total = 0;
    for (const auto& r : boots("boot-still", 703, 30, 30))
        for (double T : {1.0, 3.0, 6.0, 10.0}) {
            const size_t n = size_t(T * r.rate_hz);
            for (size_t s = 0; s + n <= r.gyro_rad_s.size(); s += n) {
                WindowEstimate e;
                REQUIRE(cnn.estimate(std::span<const Vec3>(r.gyro_rad_s.data() + s, n), r.rate_hz, e));
                for (int a = 0; a < 3; ++a) {
                    within += std::abs(e.bias_rad_s[a] - (*r.label_rad_s)[a]) <= e.sigma_rad_s[a] ? 1 : 0;
                    ++total;
                }
            }
        }
    const double frac = double(within) / double(total);
    INFO(within << " of " << total << " errors within 1 sigma");
    CHECK(frac == Approx(0.68).margin(0.05));
}

TEST_CASE("fused with >= 3 prior boots reaches a 60 s mean's RMSE within 1.25x at T = 1 s", "[sim][cnn]") {
    CnnModel cnn = shipped();
    SimConfig c;
    c.seed = 704;
    c.error.bias_instability_rad_s = 0;
    c.error.rrw_rad_s_sqrt_s = 0;
    c.error.turn_on_repeatability_rad_s = 1e-4;  // a tenth of the 1 s mean error
    const std::vector<EvalRecording> recs = simulate_boots(c, test::sweep_size(40), 61);
    EvalOptions o;
    o.windows_s = {1, 60};
    o.methods = {"mean", "cnn", "fused"};
    o.cnn = &cnn;
    o.prior_boots = 8;
    o.min_prior_boots = 3;
    auto r = evaluate(recs, o);
    REQUIRE(r.ok());
    const double fused_1 = r->protocols.at("power-up").at("fused").at("1").rmse_mrad_s;
    const double mean_60 = r->protocols.at("power-up").at("mean").at("60").rmse_mrad_s;
    const double cnn_1 = r->protocols.at("power-up").at("cnn").at("1").rmse_mrad_s;
    std::printf("fused T=1 %.4f, cnn T=1 %.4f, mean T=60 %.4f mrad/s\n", fused_1, cnn_1, mean_60);
    if (!test::judges_sweep()) return;
    CHECK(fused_1 <= 1.25 * mean_60);
    CHECK(fused_1 <= 0.5 * cnn_1);  // the prior does the work the window alone cannot
}

TEST_CASE("retraining with the same seed reproduces the validation RMSE", "[sim][cnn][train][threads]") {
    auto run = [] {
        CnnArch arch;
        SimDataOptions so;
        so.windows = 400;
        so.seed = 9;
        std::vector<TrainSample> data;
        build_sim_dataset(arch, so, data);
        CnnParams p;
        p.arch = arch;
        p.init_random(9);
        TrainOptions to;
        to.epochs = 3;
        to.seed = 9;
        const TrainReport rep = train_cnn(p, data, to);
        return std::make_pair(rep.val_rmse_mrad_s, p.fc1_w);
    };
    const auto a = run(), b = run();
    CHECK(a.first == b.first);  // bit for bit, threads included
    CHECK(a.second == b.second);
    CHECK(a.first > 0);
}

TEST_CASE("the calibrator runs the CNN on the first still window and fuses it with the prior", "[sim][cnn][pipeline]") {
    CnnModel cnn = shipped();
    for (int with_prior = 0; with_prior < 2; ++with_prior) {
        int within = 0;
        for (int boot = 0; boot < 10; ++boot) {
            SimConfig c;
            c.seed = 705;
            c.boot = uint32_t(boot);
            GyroSimulator sim(c);
            BiasPrior prior;
            if (with_prior) {
                prior.valid = true;
                prior.bias_rad_s = sim.device_mean_bias();
                prior.sigma_rad_s = Vec3::Constant(c.error.turn_on_repeatability_rad_s);
            }
            Calibrator cal(CalibratorOptions{}, c.rate_hz, prior, &cnn);
            ImuSample s;
            SimTruth t;
            for (int i = 0; i < int(3 * c.rate_hz); ++i) {
                sim.next(s, t);
                cal.update(s);
            }
            const BiasEstimate& e = cal.estimate();
            REQUIRE(e.state == CalState::Calibrated);
            CHECK(e.method == (with_prior ? BiasMethod::Fused : BiasMethod::Cnn));
            bool ok = true;
            for (int a = 0; a < 3; ++a) ok = ok && std::abs(e.bias_rad_s[a] - t.bias_rad_s[a]) < 3 * e.sigma_rad_s[a];
            within += ok ? 1 : 0;
        }
        INFO("with prior " << with_prior << ": " << within << " of 10 boots within 3 sigma on all axes");
        CHECK(within >= 9);
    }
}
