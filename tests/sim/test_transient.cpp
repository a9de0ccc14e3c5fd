// The power-on transient: sim: draws it per boot, the calibrator models it.
// Boots with a transient of 3 sigma of a 1 s mean (tau 0.3 s) against the
// same boots without one, through the calibrator as gyrod runs it (CNN on).
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <string>

#include "drivers/sim_source.h"
#include "drivers/source_uri.h"
#include "model/calibrator.h"
#include "model/cnn.h"
#include "model/lab/weights_file.h"
#include "model/prior.h"
#include "support/sim_boots.h"
#include "support/test_support.h"

using namespace gyrod;

namespace {

struct Score {
    double rms_error = 0;      // RMS over boots and axes of the served error at calibration (rad/s)
    double within_1sigma = 0;  // share of axis errors within the served sigma (-)
    double within_3sigma = 0;
    double mean_t_s = 0;  // mean time of calibration after power-on (s)
};

struct Setup {
    double transient_sigmas = 0;   // sim: transient amplitude in sigmas of a 1 s mean
    double prior_sigma_in_1s = 0;  // a prior of this many 1 s sigmas (0: none)
    double model_sigmas = CalibratorOptions{}.transient_sigmas;
    bool with_cnn = true;
    double score_at_s = -1;  // score the bias served this long after power-on (-1: at calibration)
    double sim_tau_s = 0.3;  // sim: transient time constant (s)
    double model_tau_s = CalibratorOptions{}.transient_tau_s;
};

Score run(const Setup& setup, int boots) {
    auto weights = load_weights(GYROD_WEIGHTS);
    REQUIRE(weights.ok());
    CnnModel cnn = std::move(*weights);
    Score sc;
    int n_axes = 0;
    for (int boot = 0; boot < boots; ++boot) {
        SimConfig c;
        c.seed = 4242;
        c.boot = uint32_t(boot);
        const double sigma_1s = c.error.arw_rad_s_sqrt_hz;  // sigma of a 1 s mean (rad/s)
        c.error.transient_rad_s = setup.transient_sigmas * sigma_1s;
        c.error.transient_tau_s = setup.sim_tau_s;
        GyroSimulator sim(c);
        const BiasPrior prior = test::prior_about_truth(sim, setup.prior_sigma_in_1s * sigma_1s, 99);
        CalibratorOptions opt;
        opt.transient_sigmas = setup.model_sigmas;
        opt.transient_tau_s = setup.model_tau_s;
        Calibrator cal(opt, c.rate_hz, prior, setup.with_cnn ? &cnn : nullptr);
        ImuSample s;
        SimTruth t;
        for (int i = 0; i < int(4 * c.rate_hz); ++i) {
            sim.next(s, t);
            cal.update(s);
            if (setup.score_at_s < 0 ? cal.estimate().state == CalState::Calibrated
                                     : double(sim.index()) / c.rate_hz >= setup.score_at_s)
                break;
        }
        const BiasEstimate& e = cal.estimate();
        if (setup.score_at_s < 0) REQUIRE(e.state == CalState::Calibrated);
        sc.mean_t_s += double(sim.index()) / c.rate_hz;
        // Scored against the bias that stays: the transient's remainder is gone within a second more.
        const Vec3 settled = t.bias_rad_s - t.transient_rad_s;
        for (int a = 0; a < 3; ++a) {
            const double err = e.bias_rad_s[a] - settled[a];
            sc.rms_error += err * err;
            sc.within_1sigma += std::abs(err) <= e.sigma_rad_s[a] ? 1 : 0;
            sc.within_3sigma += std::abs(err) <= 3 * e.sigma_rad_s[a] ? 1 : 0;
            ++n_axes;
        }
    }
    sc.rms_error = std::sqrt(sc.rms_error / n_axes);
    sc.within_1sigma /= n_axes;
    sc.within_3sigma /= n_axes;
    sc.mean_t_s /= boots;
    return sc;
}

void print(const char* name, const Score& s) {
    std::printf("%-44s rms %.4f mrad/s  within 1 sigma %.3f  3 sigma %.3f  calibrated at %.2f s\n", name,
                s.rms_error * 1e3, s.within_1sigma, s.within_3sigma, s.mean_t_s);
}

}  // namespace

TEST_CASE("sim: draws a power-on transient per boot that settles with its time constant", "[sim][transient]") {
    SimConfig c;
    c.seed = 7;
    c.error.transient_rad_s = 3e-3;
    c.error.transient_tau_s = 0.3;
    GyroSimulator a(c), b(c);
    c.boot = 1;
    GyroSimulator other_boot(c);
    CHECK(a.transient_rad_s() == b.transient_rad_s());
    CHECK(a.transient_rad_s() != other_boot.transient_rad_s());
    for (int ax = 0; ax < 3; ++ax) CHECK(std::abs(a.transient_rad_s()[ax]) == Approx(3e-3).margin(1.5e-3));
    CHECK(a.transient_tau_s() == Approx(0.3).margin(0.15));
    ImuSample s;
    SimTruth t;
    a.next(s, t);
    CHECK(t.transient_rad_s.isApprox(a.transient_rad_s(), 1e-12));
    for (int i = 1; i < int(a.transient_tau_s() * c.rate_hz); ++i) a.next(s, t);
    CHECK(t.transient_rad_s.isApprox(a.transient_rad_s() * std::exp(-1.0), 0.02));
    // Off, the truth carries no transient.
    SimConfig off = c;
    off.error.transient_rad_s = 0;
    GyroSimulator x(off);
    ImuSample sx;
    SimTruth tx;
    x.next(sx, tx);
    CHECK(tx.transient_rad_s.isZero());
}

TEST_CASE("sim: a delayed bump and a held step have their shapes, and sim: URIs name them", "[sim][transient]") {
    const auto truth_at = [](GyroSimulator& sim, double t_s) {
        ImuSample s;
        SimTruth t;
        while (double(sim.index()) / sim.config().rate_hz < t_s) sim.next(s, t);
        return t.transient_rad_s;
    };
    SimConfig c;
    c.seed = 8;
    c.error.transient_rad_s = 3e-3;
    c.error.transient_shape = TransientShape::Bump;
    c.error.transient_onset_s = 0.3;
    c.error.transient_duration_s = 0.4;
    {
        GyroSimulator bump(c);
        const double on = bump.transient_onset_s(), width = bump.transient_duration_s();
        CHECK(on == Approx(0.3).margin(0.15));
        CHECK(width == Approx(0.4).margin(0.2));
        CHECK(truth_at(bump, 0.5 * on).isZero());
        CHECK(truth_at(bump, on + 0.5 * width).isApprox(bump.transient_rad_s(), 0.02));
        CHECK(truth_at(bump, on + width + 0.02).isZero());
    }
    c.error.transient_shape = TransientShape::Step;
    {
        GyroSimulator step(c);
        const double on = step.transient_onset_s(), hold = step.transient_duration_s(), tau = step.transient_tau_s();
        CHECK(truth_at(step, 0.5 * on).isZero());
        CHECK(truth_at(step, on + 0.02).isApprox(step.transient_rad_s(), 1e-12));
        CHECK(truth_at(step, on + hold - 0.01).isApprox(step.transient_rad_s(), 1e-12));
        CHECK(truth_at(step, on + hold + tau).isApprox(step.transient_rad_s() * std::exp(-1.0), 0.03));
    }
    auto uri = SourceUri::parse("sim:transient=0.003,transient_shape=step,transient_onset=0.2,transient_duration=0.6");
    REQUIRE(uri.ok());
    auto cfg = sim_config_from_uri(*uri, nullptr);
    REQUIRE(cfg.ok());
    CHECK(cfg->error.transient_shape == TransientShape::Step);
    CHECK(cfg->error.transient_onset_s == 0.2);
    CHECK(cfg->error.transient_duration_s == 0.6);
    auto bad = SourceUri::parse("sim:transient_shape=wave");
    REQUIRE(bad.ok());
    auto refused = sim_config_from_uri(*bad, nullptr);
    REQUIRE_FALSE(refused.ok());
    CHECK(refused.error().message.find("exp, bump, step") != std::string::npos);
}

// The first still samples after power-up from rest count (the detector's
// look-back): clean boots gain the most from them, boots with a transient
// spend part of them on it, so the ratio is 1.23x at most; both errors fell at
// 1 s with no or a weak prior.
TEST_CASE("a power-on transient of 3 sigma costs at most 1.25x at calibration and sigma still covers",
          "[sim][transient][pipeline]") {
    const int boots = 300;
    for (double at : {-1.0, 1.0})
        for (double prior : {0.0, 2.0, 0.7}) {
            INFO("prior of " << prior << " sigmas of a 1 s mean (0: none), scored at " << at << " s (-1: calibration)");
            Setup clean{0.0, prior};
            clean.score_at_s = at;
            Setup transient = clean;
            transient.transient_sigmas = 3.0;
            const Score c = run(clean, boots), t = run(transient, boots);
            std::printf("%s, prior %.1f sigma_1s:\n", at < 0 ? "at calibration" : "1 s after power-on", prior);
            print("  clean boots", c);
            print("  3-sigma transient, tau 0.3 s", t);
            CHECK(t.rms_error <= 1.25 * c.rms_error);
            CHECK(t.within_1sigma >= 0.6);
            CHECK(t.within_3sigma >= 0.99);
        }
}

TEST_CASE("the transient model earns its place when the settling outlasts the detector's start", "[sim][transient]") {
    // tau 0.75 s: the still decision comes before the transient is gone.
    Setup slow{3.0, 2.0};
    slow.sim_tau_s = 0.75;
    Setup unmodelled = slow;
    unmodelled.model_sigmas = 0;
    const Score m = run(slow, 300), u = run(unmodelled, 300);
    print("3-sigma transient, tau 0.75 s, modelled", m);
    print("3-sigma transient, tau 0.75 s, not modelled", u);
    CHECK(m.rms_error < 0.95 * u.rms_error);
    CHECK(m.within_1sigma > u.within_1sigma);
}

TEST_CASE("a held offset in the first second is mostly left out once settled data are in", "[sim][transient]") {
    // A step of 10 sigma of a 1 s mean from 0.3 s for 0.6 s, then its decay:
    // no exponential from power-on explains it. Scored 5 s after power-up,
    // with the early data weighed against the settled ones (the default) and
    // without (early_offset_probability 0).
    struct Scored {
        double rms_rad_s = 0, within_3sigma = 0;
    };
    const auto score = [](double early_offset_probability) {
        Scored sc;
        int n = 0;
        for (int boot = 0; boot < 100; ++boot) {
            SimConfig c;
            c.seed = 2727;
            c.boot = uint32_t(boot);
            c.error.transient_rad_s = 10 * c.error.arw_rad_s_sqrt_hz;
            c.error.transient_shape = TransientShape::Step;
            c.error.transient_onset_s = 0.3;
            c.error.transient_duration_s = 0.6;
            GyroSimulator sim(c);
            CalibratorOptions o;
            o.early_offset_probability = early_offset_probability;
            Calibrator cal(o, c.rate_hz, {});
            ImuSample s;
            SimTruth t;
            while (double(sim.index()) / c.rate_hz < 5.0) {
                sim.next(s, t);
                cal.update(s);
            }
            const BiasEstimate& e = cal.estimate();
            for (int a = 0; a < 3; ++a, ++n) {
                const double err = e.bias_rad_s[a] - t.bias_rad_s[a];
                sc.rms_rad_s += err * err;
                sc.within_3sigma += std::abs(err) <= 3 * e.sigma_rad_s[a] ? 1 : 0;
            }
        }
        sc.rms_rad_s = std::sqrt(sc.rms_rad_s / n);
        sc.within_3sigma /= n;
        return sc;
    };
    const Scored weighed = score(CalibratorOptions{}.early_offset_probability), all_in = score(0);
    std::printf("10-sigma step from 0.3 s, at 5 s: rms %.3f mrad/s, %.2f within 3 sigma (all data in: %.3f, %.2f)\n",
                weighed.rms_rad_s * 1e3, weighed.within_3sigma, all_in.rms_rad_s * 1e3, all_in.within_3sigma);
    CHECK(weighed.rms_rad_s <= 0.7 * all_in.rms_rad_s);
    CHECK(weighed.within_3sigma >= 0.95);
    CHECK(all_in.within_3sigma < 0.8);  // the case is one the exponential alone gets wrong
}

// Hidden: the table behind the defaults (run with "[transient-table]").
TEST_CASE("transient model grid", "[.][transient-table]") {
    for (double sim_tau : {0.3, 0.75})
        for (double prior : {0.0, 2.0})
            for (double at : {-1.0, 1.0}) {
                std::printf("sim tau %.2f s, prior %.1f sigma_1s, scored %s\n", sim_tau, prior,
                            at < 0 ? "at calibration" : "1 s after power-on");
                Setup clean{0.0, prior, 0.0, true, at, sim_tau};
                print("  clean, not modelled", run(clean, 300));
                for (double model_sigmas : {0.0, 2.0, 3.0})
                    for (double model_tau : {0.3, 0.5, 0.75}) {
                        if (model_sigmas == 0 && model_tau != 0.3) continue;
                        char name[96];
                        std::snprintf(name, sizeof name, "  3 sigma, model %.0f sigma tau %.2f", model_sigmas,
                                      model_tau);
                        print(name, run({3.0, prior, model_sigmas, true, at, sim_tau, model_tau}, 300));
                        Setup c2 = clean;
                        c2.model_sigmas = model_sigmas;
                        c2.model_tau_s = model_tau;
                        std::snprintf(name, sizeof name, "  clean, model %.0f sigma tau %.2f", model_sigmas, model_tau);
                        if (model_sigmas > 0) print(name, run(c2, 300));
                    }
            }
}

// Issue 27's target for settling of any shape: the RMS error of the bias
// served (against the bias at that moment, the transient included) within
// 1.2x the better of the prior alone and the plain mean of everything since
// power-up, at 0.5 to 3 s, with no, a weak and a good prior. Three cells of
// the good prior miss it (issue 27's open part) and are held where they are:
// a bump over by 0.2 s, at 0.5 s, where the exponential from power-on still
// expects some of it; and two steps still held at 0.5 and 1 s, where a prior
// of 0.3 sigma outweighs the few tenths of a second that show the step (the
// better of the two is then the plain mean, which follows it).
TEST_CASE("settling of any shape: served within 1.2x the better of the prior alone and the plain mean",
          "[sim][transient]") {
    const double ts[] = {0.5, 1, 2, 3};
    struct Case {
        const char* name;
        TransientShape shape;
        double onset_s, duration_s;
    };
    const Case cases[] = {{"exp tau 0.3", TransientShape::Exponential, 0, 0.5},
                          {"bump at 0.0 for 0.2", TransientShape::Bump, 0.0, 0.2},
                          {"bump at 0.25 for 0.5", TransientShape::Bump, 0.25, 0.5},
                          {"bump at 0.5 for 0.8", TransientShape::Bump, 0.5, 0.8},
                          {"step at 0.0 for 0.2", TransientShape::Step, 0.0, 0.2},
                          {"step at 0.25 for 0.5", TransientShape::Step, 0.25, 0.5},
                          {"step at 0.5 for 0.8", TransientShape::Step, 0.5, 0.8}};
    struct Known {
        double prior_in_1s;
        const char* name;
        double at_s, ratio_max;  // measured 1.51x, 1.33x, 1.52x
    };
    const Known known[] = {{0.3, "bump at 0.0 for 0.2", 0.5, 1.6},
                           {0.3, "step at 0.25 for 0.5", 0.5, 1.45},
                           {0.3, "step at 0.5 for 0.8", 1, 1.6}};
    const int boots = test::sweep_size(200);
    const bool judged = test::judges_sweep();
    for (const double prior_in_1s : {0.0, 10.0, 0.3})
        for (const Case& k : cases) {
            double served[4] = {}, prior_only[4] = {}, mean[4] = {};
            for (int boot = 0; boot < boots; ++boot) {
                SimConfig c;
                c.seed = 616;
                c.boot = uint32_t(boot);
                const double sigma_1s = c.error.arw_rad_s_sqrt_hz;
                c.error.transient_rad_s = 3 * sigma_1s;
                c.error.transient_shape = k.shape;
                c.error.transient_onset_s = k.onset_s;
                c.error.transient_duration_s = k.duration_s;
                GyroSimulator sim(c);
                const BiasPrior prior = test::prior_about_truth(sim, prior_in_1s * sigma_1s, 98);
                CalibratorOptions o;
                o.bias_instability_rad_s = c.error.bias_instability_rad_s;  // as gyrod passes what sim: knows
                o.rrw_rad_s_sqrt_s = c.error.rrw_rad_s_sqrt_s;
                Calibrator cal(o, c.rate_hz, prior);
                ImuSample s;
                SimTruth t;
                Vec3 sum = Vec3::Zero();
                for (int i = 1, j = 0; j < 4; ++i) {
                    sim.next(s, t);
                    cal.update(s);
                    sum += s.gyro_rad_s;
                    if (double(i) / c.rate_hz + 1e-9 < ts[j]) continue;
                    served[j] += (cal.estimate().bias_rad_s - t.bias_rad_s).squaredNorm();
                    prior_only[j] += (prior.bias_rad_s - t.bias_rad_s).squaredNorm();
                    mean[j] += (sum / double(i) - t.bias_rad_s).squaredNorm();
                    ++j;
                }
            }
            std::printf("prior %4.1f sigma_1s, %-22s", prior_in_1s, k.name);
            // A weak prior is no better than the mean: the mean is the one to beat.
            const bool good_prior = prior_in_1s > 0 && prior_in_1s < 1;
            double ratio[4];
            for (int j = 0; j < 4; ++j) {
                ratio[j] = std::sqrt(served[j] / (good_prior ? std::min(prior_only[j], mean[j]) : mean[j]));
                std::printf("  %.1f s: %.2fx", ts[j], ratio[j]);
            }
            std::printf("  (served RMS over the better of prior and plain mean)\n");
            if (!judged) continue;
            for (int j = 0; j < 4; ++j) {
                double limit = 1.2;
                for (const Known& kn : known)
                    if (kn.prior_in_1s == prior_in_1s && std::string(kn.name) == k.name && kn.at_s == ts[j])
                        limit = kn.ratio_max;
                INFO("prior " << prior_in_1s << " sigma_1s, " << k.name << ", at " << ts[j] << " s");
                CHECK(ratio[j] <= limit);
            }
        }
}

TEST_CASE("a device's boots teach the calibrator its settling: none is learned away, a real one kept",
          "[sim][transient]") {
    // Twelve boots of one device, each calibrated with the prior the ones
    // before left, as gyrod keeps them. The transient prior's sigma at each
    // boot: it shrinks for a device that never settles, and grows toward a
    // 3-sigma transient's from the 2 sigmas assumed.
    for (double amplitude : {0.0, 3.0}) {
        std::vector<BootRecord> history;
        std::vector<double> sigma_at_boot;
        for (int boot = 0; boot < 12; ++boot) {
            SimConfig c;
            c.seed = 4343;
            c.boot = uint32_t(boot);
            c.error.turn_on_repeatability_rad_s = c.error.arw_rad_s_sqrt_hz;  // priors of about a 1 s mean
            c.error.transient_rad_s = amplitude * c.error.arw_rad_s_sqrt_hz;
            c.error.transient_tau_s = 0.3;
            GyroSimulator sim(c);
            const BiasPrior prior = prior_from_history(history, PriorOptions{});
            CalibratorOptions o;
            o.stationarity.gyro_noise_rad_s = c.error.arw_rad_s_sqrt_hz * std::sqrt(c.rate_hz);  // as gyrod gets it
            // The exponential's amplitude as it learns it: a learned shape
            // would take its place (tests/sim/test_learned_settling.cpp).
            o.learn_settling_shape = false;
            Calibrator cal(o, c.rate_hz, prior);
            sigma_at_boot.push_back(cal.transient_prior_sigma_rad_s(0) / 3 + cal.transient_prior_sigma_rad_s(1) / 3 +
                                    cal.transient_prior_sigma_rad_s(2) / 3);
            ImuSample s;
            SimTruth t;
            for (int i = 0; i < int(10 * c.rate_hz); ++i) {
                sim.next(s, t);
                cal.update(s);
            }
            const BiasEstimate& e = cal.estimate();
            REQUIRE(e.transient_modelled);
            history.push_back(boot_record(e, 10));
        }
        const double sigma_1s = SimConfig{}.error.arw_rad_s_sqrt_hz;
        const double late = (sigma_at_boot[8] + sigma_at_boot[9] + sigma_at_boot[10] + sigma_at_boot[11]) / 4;
        std::printf(
            "transient %.0f sigma: the transient prior at boots 1, 4, 8, 12: %.2f %.2f %.2f %.2f, "
            "boots 9-12 %.2f sigma_1s\n",
            amplitude, sigma_at_boot[0] / sigma_1s, sigma_at_boot[3] / sigma_1s, sigma_at_boot[7] / sigma_1s,
            sigma_at_boot[11] / sigma_1s, late / sigma_1s);
        INFO("amplitude " << amplitude);
        if (amplitude == 0)
            CHECK(late < 0.75 * sigma_at_boot[0]);
        else
            CHECK(late > 1.2 * sigma_at_boot[0]);
    }
}
