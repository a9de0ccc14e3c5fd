// The calibrator's process noise from the device's noise terms.
#include <catch2/catch.hpp>
#include <cmath>

#include "model/base/rng.h"
#include "model/calibrator.h"

using namespace gyrod;

TEST_CASE("B and K of the device add to the bias process noise", "[calibrator]") {
    CalibratorOptions o;
    const double floor = o.process_noise_rad_s_sqrt_s();
    CHECK(floor == Approx(o.bias_random_walk_rad_s_sqrt_s));
    o.rrw_rad_s_sqrt_s = 1e-5;
    o.bias_instability_rad_s = 1e-4;
    CHECK(o.process_noise_rad_s_sqrt_s() > 1e-5);
    CHECK(o.process_noise_rad_s_sqrt_s() == Approx(std::sqrt(floor * floor + 1e-10 + 2 * std::pow(0.664e-4, 2) / 100)));
}

TEST_CASE("nothing served is physically impossible, whatever the prior extrapolates to", "[calibrator]") {
    CalibratorOptions o;
    o.max_abs_bias_rad_s = 0.2;
    BiasPrior p;
    p.valid = true;
    p.bias_rad_s = Vec3(0.01, 0.0, 0.0);
    p.sigma_rad_s = Vec3::Constant(1e-3);
    p.has_temp_model = true;
    p.temp_slope_rad_s_per_c = Vec3::Constant(0.01);  // 10 mrad/s per degree
    p.temp_slope_sigma = Vec3::Constant(1e-4);
    p.temp_ref_c = 25;
    Calibrator cal(o, 100.0, p);
    ImuSample s;
    s.has_temp = true;
    for (int i = 0; i < 50; ++i) {
        s.t_ns = int64_t(i) * 10'000'000;
        s.temp_c = 25 + 1000.0 * (i % 2);  // 10 rad/s of bias at 1025 degC: beyond any gyro
        s.gyro_rad_s = Vec3(0.01, 0, 0);
        cal.update(s);
        const BiasEstimate& e = cal.estimate();
        REQUIRE(is_plausible(e.bias_rad_s, e.sigma_rad_s, o.max_abs_bias_rad_s));
    }
    CHECK(cal.estimate().rejected > 0);
    CHECK_FALSE(is_plausible(Vec3(0.3, 0, 0), Vec3::Constant(1e-3), 0.2));
    CHECK_FALSE(is_plausible(Vec3::Zero(), Vec3(1e-3, 0, 1e-3), 0.2));
    CHECK_FALSE(is_plausible(Vec3(NAN, 0, 0), Vec3::Constant(1e-3), 0.2));
}

TEST_CASE("a prior's tail lets data far from its center in, and the sigma says so", "[calibrator][prior]") {
    // The prior of a few boots: a 1 mrad/s half-width, as a core and a tail.
    BiasPrior tailed;
    tailed.valid = true;
    tailed.sigma_rad_s = Vec3::Constant(1e-3);
    tailed.core_sigma_rad_s = Vec3::Constant(0.8e-3);
    tailed.tail_sigma_rad_s = Vec3::Constant(3e-3);
    tailed.tail_probability = Vec3::Constant(0.1);
    BiasPrior one = tailed;  // the same half-width as one normal
    one.tail_probability.setZero();
    // This boot's bias is four half-widths from the prior's center; 1 s of
    // still data at 100 Hz tell it to 1 mrad/s.
    const double truth = 4e-3, noise = 10e-3;
    CalibratorOptions o;
    o.stationarity.gyro_noise_rad_s = noise;
    o.transient_sigmas = 0;
    constexpr int kSeeds = 100;
    const auto score = [&](const BiasPrior& p, double& rms, double& within3) {
        rms = within3 = 0;
        for (uint64_t seed = 1; seed <= kSeeds; ++seed) {
            Rng rng(seed);
            Calibrator cal(o, 100.0, p);
            ImuSample s;
            for (int i = 0; i < 100; ++i) {
                s.t_ns = int64_t(i) * 10'000'000;
                s.gyro_rad_s = Vec3(truth + rng.normal(0, noise), rng.normal(0, noise), rng.normal(0, noise));
                cal.update(s);
            }
            const double err = cal.estimate().bias_rad_s.x() - truth;
            rms += err * err / kSeeds;
            within3 += std::abs(err) <= 3 * cal.estimate().sigma_rad_s.x() ? 1.0 / kSeeds : 0;
        }
        rms = std::sqrt(rms);
    };
    double rms_tailed, within_tailed, rms_one, within_one;
    score(tailed, rms_tailed, within_tailed);
    score(one, rms_one, within_one);
    INFO("tailed: rms " << rms_tailed << ", within 3 sigma " << within_tailed << "; one normal: rms " << rms_one
                        << ", within 3 sigma " << within_one);
    CHECK(rms_tailed < 0.85 * rms_one);       // 0.80x here
    CHECK(within_tailed > within_one + 0.1);  // 0.88 against 0.68
    CHECK(within_tailed >= 0.8);
}

TEST_CASE("a device's boots teach how likely early still data carry an offset", "[calibrator][transient]") {
    const double assumed = 0.05, weight = 2.0;
    const auto learned = [&](const std::vector<double>& log_bfs) {
        return learned_early_offset_probability(assumed, weight, log_bfs);
    };
    CHECK(learned({}) == Approx(assumed));
    CHECK(learned_early_offset_probability(0.0, weight, {10.0}) == 0.0);               // off stays off
    CHECK(learned_early_offset_probability(assumed, 0.0, {10.0}) == Approx(assumed));  // not learned
    // One boot: the posterior mean of a Beta(a, b) times p B + 1 - p, in closed form.
    for (double L : {-3.0, 0.0, 1.0, 4.0}) {
        const double a = weight * assumed, b = weight * (1 - assumed), m = a / (a + b);
        const double m2 = m * (a + 1) / (a + b + 1), B = std::exp(L);
        INFO("log Bayes factor " << L);
        CHECK(learned({L}) == Approx((m + (B - 1) * m2) / (1 + (B - 1) * m)).epsilon(2e-3));
    }
    // Boots that each saw an offset: most boots have one.
    CHECK(learned(std::vector<double>(10, 10.0)) > 0.8);
    // Boots that each saw none: fewer than assumed.
    CHECK(learned(std::vector<double>(10, -2.0)) < 0.5 * assumed);
    // Boots that could not tell (a factor near 1) leave it about as assumed.
    CHECK(learned(std::vector<double>(10, 0.0)) == Approx(assumed).epsilon(1e-3));
    // One wild boot among nine clean ones neither decides it nor is ignored.
    std::vector<double> one_wild(9, -1.0);
    one_wild.push_back(1e6);  // beyond the limit a boot's factor counts at
    const double p_wild = learned(one_wild);
    CHECK(p_wild > assumed);
    CHECK(p_wild < 0.25);
    CHECK(learned({NAN, INFINITY}) == Approx(assumed));  // what is not a number says nothing
}

TEST_CASE("the calibrator learns the early-offset probability from a prior it takes in, not one it rejects",
          "[calibrator][transient]") {
    CalibratorOptions o;
    BiasPrior prior;
    prior.valid = true;
    prior.bias_rad_s = Vec3::Constant(1e-3);
    prior.sigma_rad_s = Vec3::Constant(1e-4);
    prior.early_offset_log_bfs.assign(10, 10.0);  // every boot saw an offset
    const double taught = Calibrator(o, 100, prior).early_offset_probability();
    CHECK(taught > 0.8);
    CHECK(taught == Approx(learned_early_offset_probability(o.early_offset_probability, o.early_offset_assumed_boots,
                                                            prior.early_offset_log_bfs)));
    // A prior beyond the sanity limit is not taken in, and neither are its boots.
    BiasPrior rejected = prior;
    rejected.bias_rad_s = Vec3::Constant(2 * o.max_abs_bias_rad_s);
    const Calibrator cal(o, 100, rejected);
    CHECK(cal.estimate().method == BiasMethod::None);
    CHECK(cal.early_offset_probability() == Approx(o.early_offset_probability));
    rejected = prior;
    rejected.sigma_rad_s[1] = NAN;
    CHECK(Calibrator(o, 100, rejected).early_offset_probability() == Approx(o.early_offset_probability));
}

TEST_CASE("an offset still in progress before the settle point is served once a device's boots have shown offsets",
          "[calibrator][transient]") {
    // A good prior, and from 0.5 s after power-up a step of 3 sigmas of a
    // 1 s mean that still holds at 1 s: the bias the rates carry then.
    const double noise = 10e-3, step = 3e-3;
    CalibratorOptions o;
    o.stationarity.gyro_noise_rad_s = noise;
    BiasPrior fresh;
    fresh.valid = true;
    fresh.sigma_rad_s = Vec3::Constant(0.3e-3);
    BiasPrior taught = fresh;
    taught.early_offset_log_bfs.assign(10, 10.0);  // every earlier boot saw an offset
    constexpr int kSeeds = 40;
    const auto score = [&](const BiasPrior& p, double held, double& rms, double& within3) {
        rms = within3 = 0;
        for (uint64_t seed = 1; seed <= kSeeds; ++seed) {
            Rng rng(seed);
            Calibrator cal(o, 100.0, p);
            ImuSample s;
            for (int i = 1; i <= 100; ++i) {
                s.t_ns = int64_t(i) * 10'000'000;
                const double truth = i > 50 ? held : 0.0;
                s.gyro_rad_s =
                    Vec3(truth + rng.normal(0, noise), truth + rng.normal(0, noise), truth + rng.normal(0, noise));
                cal.update(s);
            }
            for (int a = 0; a < 3; ++a) {
                const double err = cal.estimate().bias_rad_s[a] - held;
                rms += err * err / (3 * kSeeds);
                within3 += std::abs(err) <= 3 * cal.estimate().sigma_rad_s[a] ? 1.0 / (3 * kSeeds) : 0;
            }
        }
        rms = std::sqrt(rms);
    };
    double rms_fresh, within_fresh, rms_taught, within_taught;
    score(fresh, step, rms_fresh, within_fresh);
    score(taught, step, rms_taught, within_taught);
    INFO("fresh: rms " << rms_fresh << ", within 3 sigma " << within_fresh << "; taught: rms " << rms_taught
                       << ", within 3 sigma " << within_taught);
    CHECK(Calibrator(o, 100.0, fresh).early_offset_probability() == Approx(o.early_offset_probability));
    CHECK(within_fresh < 0.5);  // the prior's few boots believe no offset: the step is not served
    CHECK(within_taught > within_fresh + 0.3);
    CHECK(within_taught >= 0.85);
    CHECK(rms_taught < 0.8 * rms_fresh);
    // A clean boot of the same taught device looks like an offset that has
    // not shown yet: it is served more of its recent data than of the prior,
    // still better than the plain mean of its still data, and as honestly.
    double rms_clean, within_clean;
    score(taught, 0.0, rms_clean, within_clean);
    INFO("clean boot, taught: rms " << rms_clean << ", within 3 sigma " << within_clean);
    CHECK(rms_clean < 0.9 * noise / std::sqrt(100.0));
    CHECK(within_clean >= 0.95);
}

namespace {
// Samples at 100 Hz from from_s to until_s after the first one: white noise
// about `held` between held_from_s and held_to_s, about 0 elsewhere.
void feed_held(Calibrator& cal, Rng& rng, double noise, const Vec3& held, double held_from_s, double held_to_s,
               double from_s, double until_s) {
    ImuSample s;
    for (int i = int(std::lround(from_s * 100)) + 1; i <= int(std::lround(until_s * 100)); ++i) {
        s.t_ns = int64_t(i) * 10'000'000;
        const double t_s = double(i - 1) / 100.0;
        const Vec3 truth = t_s >= held_from_s && t_s < held_to_s ? held : Vec3::Zero();
        s.gyro_rad_s = truth + Vec3(rng.normal(0, noise), rng.normal(0, noise), rng.normal(0, noise));
        cal.update(s);
    }
}
}  // namespace

TEST_CASE("a boot measures its settling profile against its settled data, once it has some",
          "[calibrator][transient]") {
    const double noise = 10e-3;  // per sample: 1e-3 rad/s in a 1 s mean
    CalibratorOptions o;
    o.stationarity.gyro_noise_rad_s = noise;
    Rng rng(11);
    Calibrator cal(o, 100.0, {});
    // Held 5e-3 on x from 0.5 to 1 s: bins 2 and 3 of 0.25 s.
    feed_held(cal, rng, noise, Vec3(5e-3, 0, 0), 0.5, 1.0, 0, 1.4);
    CHECK_FALSE(cal.estimate().settling.measured());  // nothing settled yet
    feed_held(cal, rng, noise, Vec3::Zero(), 0, 0, 1.4, 4.0);
    const SettlingProfile& p = cal.estimate().settling;
    REQUIRE(p.measured());
    CHECK(p.bin_s == o.block_s);
    REQUIRE(p.bins == 6);  // transient_settle_s in blocks
    for (int k = 0; k < p.bins; ++k) {
        INFO("bin " << k);
        const double v = p.var_rad2_s2[size_t(k)];
        REQUIRE(v > 0);
        // A bin's mean of 25 samples against the settled mean: 2e-3 rad/s of noise.
        CHECK(std::sqrt(v) == Approx(std::sqrt(noise * noise / 25 + noise * noise / 250)).epsilon(0.15));
        const double expected_x = k == 2 || k == 3 ? 5e-3 : 0.0;
        CHECK(std::abs(p.offset_rad_s[size_t(k)].x() - expected_x) < 4 * std::sqrt(v));
        CHECK(std::abs(p.offset_rad_s[size_t(k)].y()) < 4 * std::sqrt(v));
    }
    CHECK(boot_record(cal.estimate(), 4.0).settling.bins == 6);  // into the history
    // A later settle point: bins wider than a block, as many as a profile holds.
    o.transient_settle_s = 8.0;
    Calibrator late(o, 100.0, {});
    feed_held(late, rng, noise, Vec3::Zero(), 0, 0, 0, 10.0);
    REQUIRE(late.estimate().settling.measured());
    CHECK(late.estimate().settling.bin_s == Approx(0.5));
    CHECK(late.estimate().settling.bins == kMaxSettlingBins);
    for (int k = 0; k < kMaxSettlingBins; ++k) CHECK(late.estimate().settling.var_rad2_s2[size_t(k)] > 0);
}

TEST_CASE("boots that show a held step teach its shape, and the step in progress is served with its sigma",
          "[calibrator][transient]") {
    // Ten earlier boots' profiles: a step of 3e-3 (3 sigmas of a 1 s mean)
    // of either sign per axis in bins 2 to 5 (0.5 to 1.5 s), with the noise
    // of a 0.25 s bin; and ten of noise alone.
    const double noise = 10e-3, step = 3e-3, v = 4.4e-6;
    CalibratorOptions o;
    o.stationarity.gyro_noise_rad_s = noise;
    BiasPrior fresh;
    fresh.valid = true;
    fresh.sigma_rad_s = Vec3::Constant(0.3e-3);
    BiasPrior stepped = fresh, quiet = fresh;
    Rng profile_rng(5);
    for (int boot = 0; boot < 10; ++boot) {
        SettlingProfile with, without;
        with.bin_s = without.bin_s = o.block_s;
        with.bins = without.bins = 6;
        const Vec3 sign(profile_rng.uniform() < 0.5 ? -1 : 1, profile_rng.uniform() < 0.5 ? -1 : 1,
                        profile_rng.uniform() < 0.5 ? -1 : 1);
        for (size_t k = 0; k < 6; ++k) {
            const Vec3 n1(profile_rng.normal(0, std::sqrt(v)), profile_rng.normal(0, std::sqrt(v)),
                          profile_rng.normal(0, std::sqrt(v)));
            const Vec3 n2(profile_rng.normal(0, std::sqrt(v)), profile_rng.normal(0, std::sqrt(v)),
                          profile_rng.normal(0, std::sqrt(v)));
            with.offset_rad_s[k] = (k >= 2 ? step : 0.0) * sign + n1;
            without.offset_rad_s[k] = n2;
            with.var_rad2_s2[k] = without.var_rad2_s2[k] = v;
        }
        stepped.settling_profiles.push_back(with);
        quiet.settling_profiles.push_back(without);
    }
    constexpr int kSeeds = 40;
    // At 1 s into a boot whose step (of a sign drawn per seed) began at 0.5 s.
    const auto score = [&](const BiasPrior& p, double& rms, double& within3, bool& learned) {
        rms = within3 = 0;
        learned = true;
        for (uint64_t seed = 1; seed <= kSeeds; ++seed) {
            Rng rng(seed);
            Calibrator cal(o, 100.0, p);
            const Vec3 held = step * Vec3(seed % 2 ? 1 : -1, seed % 3 ? 1 : -1, 1);
            feed_held(cal, rng, noise, held, 0.5, 1.5, 0, 1.0);
            learned = learned && cal.settling_shape_learned();
            for (int a = 0; a < 3; ++a) {
                const double err = cal.estimate().bias_rad_s[a] - held[a];
                rms += err * err / (3 * kSeeds);
                within3 += std::abs(err) <= 3 * cal.estimate().sigma_rad_s[a] ? 1.0 / (3 * kSeeds) : 0;
            }
        }
        rms = std::sqrt(rms);
    };
    double rms_fresh, within_fresh, rms_stepped, within_stepped, rms_quiet, within_quiet;
    bool learned_fresh, learned_stepped, learned_quiet;
    score(fresh, rms_fresh, within_fresh, learned_fresh);
    score(stepped, rms_stepped, within_stepped, learned_stepped);
    score(quiet, rms_quiet, within_quiet, learned_quiet);
    INFO("fresh: rms " << rms_fresh << ", within 3 sigma " << within_fresh << "; stepped: rms " << rms_stepped
                       << ", within 3 sigma " << within_stepped << "; quiet: within 3 sigma " << within_quiet);
    CHECK_FALSE(learned_fresh);
    CHECK_FALSE(learned_quiet);  // noise alone is no shape: the exponential stands
    CHECK(within_quiet == Approx(within_fresh).margin(1e-9));
    CHECK(learned_stepped);
    CHECK(within_fresh < 0.5);  // the step is not served
    CHECK(within_stepped >= 0.95);
    CHECK(rms_stepped < 0.8 * rms_fresh);
    // How far the profiles stood beyond the exponential, once weighed.
    for (const BiasPrior* p : {&fresh, &stepped, &quiet}) {
        Rng rng(2);
        Calibrator cal(o, 100.0, *p);
        CHECK(std::isnan(cal.settling_shape_deviate()));  // not before the first still sample
        // Taken at the first still sample, before this boot's first block,
        // so the sigma served until that block takes it too.
        feed_held(cal, rng, noise, Vec3::Zero(), 0, 0, 0, 0.45);
        REQUIRE(cal.estimate().still);
        REQUIRE(cal.estimate().updates == 0);
        CHECK(cal.settling_shape_learned() == (p == &stepped));
        if (p != &fresh) CHECK(std::isfinite(cal.settling_shape_deviate()));
        feed_held(cal, rng, noise, Vec3::Zero(), 0, 0, 0.45, 1.0);
        REQUIRE(cal.estimate().updates > 0);
        if (p == &fresh) CHECK(std::isnan(cal.settling_shape_deviate()));  // no profiles to weigh
        if (p == &stepped) CHECK(cal.settling_shape_deviate() > o.settling_shape_sigmas);
        if (p == &quiet) CHECK(cal.settling_shape_deviate() < o.settling_shape_sigmas);
    }
    // Off, or beyond any evidence (--settling-shape-sigmas and
    // --settling-shape-possible-sigmas 1000), the shape is not learned, nor
    // taken in part.
    o.settling_shape_sigmas = 1000;
    o.settling_shape_possible_sigmas = 1000;
    score(stepped, rms_stepped, within_stepped, learned_stepped);
    CHECK_FALSE(learned_stepped);
    CHECK(within_stepped == Approx(within_fresh).margin(1e-9));
    o.settling_shape_sigmas = CalibratorOptions{}.settling_shape_sigmas;
    o.settling_shape_possible_sigmas = CalibratorOptions{}.settling_shape_possible_sigmas;
    o.learn_settling_shape = false;
    score(stepped, rms_stepped, within_stepped, learned_stepped);
    CHECK_FALSE(learned_stepped);
    CHECK(within_stepped == Approx(within_fresh).margin(1e-9));
    o.learn_settling_shape = true;
    // Possible but not taken (the deviate halfway between
    // --settling-shape-possible-sigmas and --settling-shape-sigmas): the bias
    // served is the exponential's to the bit, the sigma takes half the
    // shape's offset, and more of the step is covered.
    double z_stepped = NAN;
    {
        Rng rng(2);
        Calibrator cal(o, 100.0, stepped);
        feed_held(cal, rng, noise, Vec3::Zero(), 0, 0, 0, 1.0);
        z_stepped = cal.settling_shape_deviate();
    }
    REQUIRE(std::isfinite(z_stepped));
    CalibratorOptions ruled_out = o;
    ruled_out.settling_shape_sigmas = z_stepped + 1;
    ruled_out.settling_shape_possible_sigmas = 1000;
    CalibratorOptions possible = ruled_out;
    possible.settling_shape_possible_sigmas = z_stepped - 1;
    double wider_at_1s = 0, within3_ruled_out = 0, within3_possible = 0;
    for (uint64_t seed = 1; seed <= kSeeds; ++seed) {
        Rng rng_a(seed), rng_b(seed);
        Calibrator a(ruled_out, 100.0, stepped), b(possible, 100.0, stepped);
        const Vec3 held = step * Vec3(seed % 2 ? 1 : -1, seed % 3 ? 1 : -1, 1);
        for (double t = 0.25; t <= 3.0 + 1e-9; t += 0.25) {
            feed_held(a, rng_a, noise, held, 0.5, 1.5, t - 0.25, t);
            feed_held(b, rng_b, noise, held, 0.5, 1.5, t - 0.25, t);
            INFO("seed " << seed << ", " << t << " s");
            CHECK_FALSE(b.settling_shape_learned());
            CHECK(a.estimate().bias_rad_s == b.estimate().bias_rad_s);
            for (int ax = 0; ax < 3; ++ax) CHECK(b.estimate().sigma_rad_s[ax] >= a.estimate().sigma_rad_s[ax]);
            if (b.estimate().updates > 0) {
                CHECK(a.settling_shape_possible() == 0);
                CHECK(b.settling_shape_possible() == Approx(0.5));
            }
            if (std::abs(t - 1.0) > 1e-9) continue;
            for (int ax = 0; ax < 3; ++ax) {
                wider_at_1s += b.estimate().sigma_rad_s[ax] / a.estimate().sigma_rad_s[ax] / (3 * kSeeds);
                const double err = a.estimate().bias_rad_s[ax] - held[ax];
                within3_ruled_out += std::abs(err) <= 3 * a.estimate().sigma_rad_s[ax] ? 1.0 / (3 * kSeeds) : 0;
                within3_possible += std::abs(err) <= 3 * b.estimate().sigma_rad_s[ax] ? 1.0 / (3 * kSeeds) : 0;
            }
        }
    }
    INFO("at 1 s, sigma " << wider_at_1s << "x; within 3 sigma " << within3_ruled_out << " ruled out, "
                          << within3_possible << " possible");
    CHECK(wider_at_1s > 1.5);
    CHECK(within3_possible > within3_ruled_out + 0.2);
    // After the settle point, nothing is left of it.
    {
        Rng rng_a(3), rng_b(3);
        Calibrator a(ruled_out, 100.0, stepped), b(possible, 100.0, stepped);
        feed_held(a, rng_a, noise, Vec3::Zero(), 0, 0, 0, 4.0);
        feed_held(b, rng_b, noise, Vec3::Zero(), 0, 0, 0, 4.0);
        CHECK(b.estimate().sigma_rad_s == a.estimate().sigma_rad_s);
    }
}

TEST_CASE("an offset whose timing wanders from boot to boot teaches its shape though no one bin stands out",
          "[calibrator][transient]") {
    // Thirty earlier boots' profiles over a 3 s settle point (12 bins of
    // 0.25 s): an offset of either sign per axis held over 4 neighbouring
    // bins, from bin 4 to 8 by the boot, with the noise of a 0.25 s bin.
    const double noise = 10e-3, v = 4.4e-6, offset = std::sqrt(0.25 * v);
    CalibratorOptions o;
    o.stationarity.gyro_noise_rad_s = noise;
    o.transient_settle_s = 3.0;
    constexpr int kBins = 12, kBoots = 30;
    BiasPrior wandering;
    wandering.valid = true;
    wandering.sigma_rad_s = Vec3::Constant(0.3e-3);
    BiasPrior quiet = wandering;
    Rng rng(17);
    const auto normal3 = [&] {
        return Vec3(rng.normal(0, std::sqrt(v)), rng.normal(0, std::sqrt(v)), rng.normal(0, std::sqrt(v)));
    };
    for (int boot = 0; boot < kBoots; ++boot) {
        SettlingProfile with, without;
        with.bin_s = without.bin_s = o.block_s;
        with.bins = without.bins = kBins;
        const Vec3 sign(rng.uniform() < 0.5 ? -1 : 1, rng.uniform() < 0.5 ? -1 : 1, rng.uniform() < 0.5 ? -1 : 1);
        const int first = 4 + int(rng.uniform() * 5);
        for (int k = 0; k < kBins; ++k) {
            const size_t i = size_t(k);
            with.offset_rad_s[i] = (k >= first && k < first + 4 ? offset : 0.0) * sign + normal3();
            without.offset_rad_s[i] = normal3();
            with.var_rad2_s2[i] = without.var_rad2_s2[i] = v;
        }
        wandering.settling_profiles.push_back(with);
        quiet.settling_profiles.push_back(without);
    }
    // No one bin's mean square stands out by settling_shape_sigmas, even
    // before the exponential's share is taken from it: a test of single bins
    // would not learn this shape.
    double z_bin_max = -INFINITY;
    const double n = 3.0 * kBoots, h = 2.0 / (9.0 * n);
    for (size_t k = 0; k < kBins; ++k) {
        double sum2 = 0;
        for (const SettlingProfile& p : wandering.settling_profiles) sum2 += p.offset_rad_s[k].squaredNorm();
        z_bin_max = std::max(z_bin_max, (std::cbrt(sum2 / v / n) - (1.0 - h)) / std::sqrt(h));
    }
    INFO("the largest bin's normal deviate: " << z_bin_max);
    CHECK(z_bin_max < o.settling_shape_sigmas);
    // Their sum over the run the offset wanders in does: the shape is learned.
    const auto learns = [&](const BiasPrior& p) {
        Rng data(9);
        Calibrator cal(o, 100.0, p);
        feed_held(cal, data, noise, Vec3::Zero(), 0, 0, 0, 1.0);
        REQUIRE(cal.estimate().updates > 0);
        return cal.settling_shape_learned();
    };
    CHECK(learns(wandering));
    CHECK_FALSE(learns(quiet));  // over 78 runs of bins, noise alone is still no shape
}

TEST_CASE("settling profiles beyond reason teach no shape and cannot make the estimate implausible",
          "[calibrator][transient]") {
    const double noise = 10e-3;
    CalibratorOptions o;
    o.stationarity.gyro_noise_rad_s = noise;
    for (const double offset : {1e150, 1e-1, double(NAN), double(INFINITY)}) {
        BiasPrior p;
        p.valid = true;
        p.sigma_rad_s = Vec3::Constant(0.3e-3);
        SettlingProfile s;
        s.bin_s = o.block_s;
        s.bins = 6;
        s.offset_rad_s.fill(Vec3::Constant(offset));
        s.var_rad2_s2.fill(4e-6);
        p.settling_profiles.assign(5, s);
        Rng rng(3);
        Calibrator cal(o, 100.0, p);
        feed_held(cal, rng, noise, Vec3::Zero(), 0, 0, 0, 3.0);
        const BiasEstimate& e = cal.estimate();
        INFO("offset " << offset);
        CHECK(is_plausible(e.bias_rad_s, e.sigma_rad_s, o.max_abs_bias_rad_s));
        if (!std::isfinite(offset) || offset > 1) CHECK_FALSE(cal.settling_shape_learned());
        CHECK(cal.sigma_at(int64_t(1e9)).allFinite());
    }
}
