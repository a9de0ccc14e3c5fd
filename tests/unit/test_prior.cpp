// The prior from earlier boots: its spread, its temperature model, its aging.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <utility>

#include "model/base/rng.h"
#include "model/calibrator.h"
#include "model/prior.h"

using namespace gyrod;

namespace {
std::vector<BootRecord> warm_history(int n, double slope, Rng& rng) {
    std::vector<BootRecord> h;
    for (int i = 0; i < n; ++i) {
        BootRecord b;
        b.temp_c = 15.0 + 25.0 * double(i) / (n - 1);
        b.has_temp = true;
        for (int a = 0; a < 3; ++a) b.bias_rad_s[a] = 0.01 * (a + 1) + slope * (b.temp_c - 25.0) + rng.normal(0, 5e-5);
        b.sigma_rad_s = Vec3::Constant(5e-5);
        b.unix_s = 1e9 + i * 86400.0;
        h.push_back(b);
    }
    return h;
}
}  // namespace

TEST_CASE("the prior comes from boot history", "[state][prior]") {
    std::vector<BootRecord> h;
    CHECK_FALSE(prior_from_history(h, {}).valid);
    h.push_back({Vec3(0.01, 0, 0), Vec3::Constant(1e-4), 0, false, 0, 1});
    auto one = prior_from_history(h, {});
    REQUIRE(one.valid);
    CHECK(one.sigma_rad_s.x() > 5e-3);  // default repeatability before history can tell
    for (int i = 0; i < 9; ++i)
        h.push_back({Vec3(0.01 + 1e-4 * (i % 3 - 1), 0, 0), Vec3::Constant(1e-4), 0, false, 0, 1});
    auto many = prior_from_history(h, {});
    CHECK(many.bias_rad_s.x() == Approx(0.01).margin(1e-4));
    CHECK(many.sigma_rad_s.x() < 1e-3);
}

TEST_CASE("a bias-vs-temperature slope is learned from history and shifts the prior", "[prior][temperature]") {
    Rng rng(51);
    auto h = warm_history(8, 2e-4, rng);
    h[3].bias_rad_s.x() += 0.01;  // one bad boot must not bend a robust fit
    const BiasPrior p = prior_from_history(h, {});
    REQUIRE(p.valid);
    REQUIRE(p.has_temp_model);
    for (int a = 0; a < 3; ++a) CHECK(p.temp_slope_rad_s_per_c[a] == Approx(2e-4).epsilon(0.10));
    CHECK(p.sigma_rad_s.maxCoeff() < 3e-4);  // far tighter than the 4e-3 spread a slope-blind prior sees

    // The calibrator serves the prior at the temperature it sees, before any still data.
    Calibrator cal(CalibratorOptions{}, 200.0, p);
    ImuSample s;
    s.has_temp = true;
    s.temp_c = 35.0;
    s.gyro_rad_s = Vec3(1, 1, 1);  // moving: no measurement, prior only
    cal.update(s);
    const double expect = 0.01 + 2e-4 * (35.0 - 25.0);
    CHECK(cal.estimate().bias_rad_s.x() == Approx(expect).margin(2e-4));

    // Too narrow a temperature span: no slope is claimed.
    for (auto& b : h) b.temp_c = 25.0 + 0.1 * b.temp_c / 40.0;
    CHECK_FALSE(prior_from_history(h, {}).has_temp_model);
}

TEST_CASE("time since the last boot widens the prior", "[prior]") {
    Rng rng(52);
    auto h = warm_history(6, 0.0, rng);
    for (auto& b : h) b.has_temp = false;
    const BiasPrior fresh = prior_from_history(h, {}, h.back().unix_s + 3600);
    const BiasPrior old = prior_from_history(h, {}, h.back().unix_s + 400 * 86400.0);
    const BiasPrior no_clock = prior_from_history(h, {});
    CHECK(old.sigma_rad_s.x() > 2 * fresh.sigma_rad_s.x());
    CHECK(fresh.sigma_rad_s.x() > no_clock.sigma_rad_s.x());
    CHECK(fresh.sigma_rad_s.x() < old.sigma_rad_s.x());
    // 400 days at 2e-4 rad/s/sqrt(day): about 4e-3 rad/s of added spread.
    CHECK(old.sigma_rad_s.x() == Approx(std::sqrt(std::pow(no_clock.sigma_rad_s.x(), 2) + 4e-8 * 400)).epsilon(0.01));
}

TEST_CASE("the turn-on spread is learned from the first boots, and one wild boot does not decide it", "[prior]") {
    PriorOptions po;
    po.default_repeatability_rad_s = 1e-3;
    const auto boot = [](double x) { return BootRecord{Vec3(x, x, x), Vec3::Zero(), 0, false, 0, 10}; };
    // One boot says nothing of the spread: the sigma is the configured one's.
    std::vector<BootRecord> h{boot(0.010)};
    CHECK(prior_from_history(h, po).sigma_rad_s.x() == Approx(1e-3 * std::sqrt(2.0)).epsilon(0.01));
    // Two that agree closely count for something; two far apart widen it.
    h.push_back(boot(0.010 + 2e-5));
    const double agree = prior_from_history(h, po).sigma_rad_s.x();
    CHECK(agree < 0.3e-3);
    h.back() = boot(0.010 + 8e-3);
    CHECK(prior_from_history(h, po).sigma_rad_s.x() > 4e-3);
    // Five that agree and one wild: the spread stays near the five's.
    h = {boot(0.010), boot(0.01002), boot(0.00998), boot(0.01001), boot(0.00999), boot(0.030)};
    const BiasPrior wild = prior_from_history(h, po);
    CHECK(wild.bias_rad_s.x() == Approx(0.010).margin(2e-5));
    CHECK(wild.sigma_rad_s.x() < 1e-4);
    // With no width the spread is taken as known.
    po.repeatability_decades = 0;
    CHECK(prior_from_history(h, po).sigma_rad_s.x() == Approx(1e-3 * std::sqrt(1.0 + 1.0 / 6)).epsilon(1e-6));
}

TEST_CASE("from six boots each counts in full unless it is wild: the next boot's tails are light", "[prior]") {
    PriorOptions po;
    po.default_repeatability_rad_s = 1e-3;
    const auto boot = [](double x) { return BootRecord{Vec3(x, x, x), Vec3::Zero(), 0, false, 0, 10}; };
    // Twelve boots of a normal scatter of 1e-3 (fixed draws).
    Rng rng(2712);
    std::vector<BootRecord> h;
    for (int i = 0; i < 12; ++i) h.push_back(boot(0.01 + 1e-3 * rng.normal()));
    const BiasPrior p = prior_from_history(h, po);
    const double s_next = 1e-3 * std::sqrt(1.0 + 1.0 / 12);
    CHECK(p.sigma_rad_s.x() == Approx(s_next).epsilon(0.3));
    // No boot wild: as the plain scatter, all of them counting in full.
    PriorOptions plain = po;
    plain.wild_boot_probability = 0;
    const BiasPrior q = prior_from_history(h, plain);
    CHECK(p.sigma_rad_s.x() == Approx(q.sigma_rad_s.x()).epsilon(0.03));
    CHECK(p.tail_sigma_rad_s.x() == Approx(q.tail_sigma_rad_s.x()).epsilon(0.05));
    // One of them wild: the spread hardly moves, where the plain one triples.
    h[5] = boot(0.05);
    const BiasPrior wild = prior_from_history(h, po);
    CHECK(wild.sigma_rad_s.x() < 1.2 * p.sigma_rad_s.x());
    CHECK(wild.bias_rad_s.x() == Approx(p.bias_rad_s.x()).margin(5e-4));
    CHECK(prior_from_history(h, plain).sigma_rad_s.x() > 3 * p.sigma_rad_s.x());
}

TEST_CASE("a prior from a few boots has a tail: two normals that keep its half-widths", "[prior]") {
    PriorOptions po;
    po.default_repeatability_rad_s = 1e-3;
    const auto boot = [](double x) { return BootRecord{Vec3(x, x, x), Vec3::Zero(), 0, false, 0, 10}; };
    // One boot: one normal, as before.
    std::vector<BootRecord> h{boot(0.010)};
    CHECK(prior_from_history(h, po).tail_probability.x() == 0);
    // Three boots, two of them close: a plain scatter (a MAD would be the
    // smaller gap), and a tail.
    h = {boot(0.010), boot(0.0101), boot(0.0125)};
    const BiasPrior p = prior_from_history(h, po);
    CHECK(p.sigma_rad_s.x() > 1e-3);
    REQUIRE(p.tail_probability.x() == Approx(po.tail_probability));
    CHECK(p.core_sigma_rad_s.x() < p.sigma_rad_s.x());
    CHECK(p.tail_sigma_rad_s.x() > 2 * p.sigma_rad_s.x());
    // The two normals keep the 68.27 % half-width.
    const auto within = [](double h, double s) { return std::erf(h / (std::sqrt(2.0) * s)); };
    const double q = p.tail_probability.x(), h1 = p.sigma_rad_s.x();
    CHECK((1 - q) * within(h1, p.core_sigma_rad_s.x()) + q * within(h1, p.tail_sigma_rad_s.x()) ==
          Approx(0.682689).margin(1e-4));
    // Off: one normal of that half-width.
    po.tail_probability = 0;
    const BiasPrior one = prior_from_history(h, po);
    CHECK(one.tail_probability.x() == 0);
    CHECK(one.sigma_rad_s.x() == Approx(p.sigma_rad_s.x()));
}

TEST_CASE("the boots' own measures of the power-on transient reach the prior", "[prior][transient]") {
    std::vector<BootRecord> h;
    for (int i = 0; i < 5; ++i) {
        BootRecord b{Vec3::Constant(0.01), Vec3::Constant(1e-4), 0, false, 0, 5};
        b.has_transient = true;
        b.transient_rad_s = Vec3::Constant(1e-3 * i);
        b.transient_sigma_rad_s = Vec3::Constant(2e-3);
        h.push_back(b);
    }
    h.push_back({Vec3::Constant(0.01), Vec3::Constant(1e-4), 0, false, 0, 5});  // none measured: left out
    BootRecord bad = h.front();
    bad.transient_sigma_rad_s = Vec3(2e-3, 0, 2e-3);  // a measure without a spread says nothing
    h.push_back(bad);
    const BiasPrior p = prior_from_history(h, {});
    REQUIRE(p.transients.size() == 5);
    CHECK(p.transients[3].amplitude_rad_s.y() == Approx(3e-3));
    CHECK(p.transients[3].var_rad2_s2.z() == Approx(4e-6));
    CHECK(prior_from_history({{Vec3::Constant(0.01), Vec3::Constant(1e-4), 0, false, 0, 5}}, {}).transients.empty());
}

TEST_CASE("the boots' early-offset Bayes factors reach the prior, in order", "[prior][transient]") {
    std::vector<BootRecord> h;
    for (double L : {2.0, -1.5, 7.0}) {
        BootRecord b{Vec3::Constant(0.01), Vec3::Constant(1e-4), 0, false, 0, 5};
        b.has_early_offset = true;
        b.early_offset_log_bf = L;
        h.push_back(b);
    }
    h.push_back({Vec3::Constant(0.01), Vec3::Constant(1e-4), 0, false, 0, 5});  // none measured: left out
    const BiasPrior p = prior_from_history(h, {});
    REQUIRE(p.early_offset_log_bfs == std::vector<double>{2.0, -1.5, 7.0});
}

TEST_CASE("the boots' settling profiles reach the prior, in order", "[prior][transient]") {
    std::vector<BootRecord> h;
    for (double x : {1e-3, -2e-3}) {
        BootRecord b{Vec3::Constant(0.01), Vec3::Constant(1e-4), 0, false, 0, 5};
        b.settling.bin_s = 0.25;
        b.settling.bins = 2;
        b.settling.offset_rad_s[1] = Vec3(x, 0, 0);
        b.settling.var_rad2_s2 = {4e-6, 4e-6};
        h.push_back(b);
    }
    h.push_back({Vec3::Constant(0.01), Vec3::Constant(1e-4), 0, false, 0, 5});  // none measured: left out
    const BiasPrior p = prior_from_history(h, {});
    REQUIRE(p.settling_profiles.size() == 2);
    CHECK(p.settling_profiles[0].offset_rad_s[1].x() == 1e-3);
    CHECK(p.settling_profiles[1].offset_rad_s[1].x() == -2e-3);
}

TEST_CASE("a spread about the boots' own noise: flat below that noise, the prior's sigma covers it", "[prior]") {
    // Each boot's record is its bias, a draw of the spread about the device
    // mean, measured with noise as large as the spread; the next boot's bias
    // is a new draw. Its 68 % half-width should hold a normal's shares.
    static constexpr double kSpread = 3e-4, kNoise = 3e-4;  // (rad/s)
    const auto coverage = [](int boots, bool flat) {
        PriorOptions po;
        po.spread_flat_below_noise = flat;
        Rng rng(4407 + uint64_t(boots));
        double within1 = 0, within3 = 0, n = 0;
        for (int d = 0; d < 300; ++d) {
            const Vec3 mean(rng.normal(0, 0.01), rng.normal(0, 0.01), rng.normal(0, 0.01));
            std::vector<BootRecord> h;
            for (int b = 0; b < boots; ++b) {
                BootRecord r;
                for (int a = 0; a < 3; ++a) r.bias_rad_s[a] = mean[a] + rng.normal(0, kSpread) + rng.normal(0, kNoise);
                r.sigma_rad_s = Vec3::Constant(kNoise);
                r.still_s = 10;
                h.push_back(r);
            }
            const BiasPrior p = prior_from_history(h, po);
            for (int a = 0; a < 3; ++a) {
                const double err = std::abs(p.bias_rad_s[a] - (mean[a] + rng.normal(0, kSpread)));
                within1 += err <= p.sigma_rad_s[a];
                within3 += err <= 3 * p.sigma_rad_s[a];
                n += 1;
            }
        }
        std::printf("%2d boots, %-22s %.3f within 1 sigma, %.3f within 3\n", boots,
                    flat ? "flat below the noise:" : "log-normal throughout:", within1 / n, within3 / n);
        return std::pair{within1 / n, within3 / n};
    };
    // Nine boots, as a device has after a week of daily use. (At thirty, on
    // 700 devices: 0.624 / 0.963 by default, 0.663 / 0.981 flat.)
    // The log-normal alone gathers the decades of spread below the noise,
    // which the scatter cannot rule out: on many devices the sigma collapses
    // toward the center's error.
    const auto [log1, log3] = coverage(9, false);
    CHECK(log1 < 0.65);
    CHECK(log3 < 0.96);
    const auto [flat1, flat3] = coverage(9, true);
    CHECK(flat1 >= 0.62);
    CHECK(flat1 <= 0.75);
    CHECK(flat3 >= 0.98);
}
