// The array's fusion: grid alignment, weights from the noise, the fault rule.
#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "model/array_fusion.h"

using namespace gyrod;

namespace {
// n members of white noise `sigma_rad_s[i]` around 0 (corrected), at rate_hz each.
struct Rig {
    ArrayFusion fusion;
    std::mt19937_64 rng{7};
    std::vector<double> sigma;
    std::vector<double> rate;
    std::vector<ArraySample> out;
    Rig(std::vector<double> sigma_, std::vector<double> rate_, ArrayOptions o = {})
        : fusion(o, sigma_.size(), *std::min_element(rate_.begin(), rate_.end())), sigma(sigma_), rate(rate_) {}
    // Feeds [t0, t1) s; offset(i, t) adds to member i's corrected rate; alive(i, t) says whether it sends.
    template <class Offset, class Alive>
    void run(double t0_s, double t1_s, Offset offset, Alive alive) {
        const double step = 1e-3;  // interleave members in 1 ms steps of sample time
        for (double t = t0_s; t < t1_s; t += step) {
            for (size_t i = 0; i < sigma.size(); ++i) {
                const double period = 1 / rate[i];
                if (std::fmod(t + 1e-9, period) >= step || !alive(i, t)) continue;
                std::normal_distribution<double> g(0, sigma[i]);
                ArrayMemberInput in;
                in.t_ns = int64_t(std::llround(t * 1e9));
                in.corrected_rad_s = Vec3(g(rng), g(rng), g(rng)) + Vec3::Constant(offset(i, t));
                in.bias_rad_s = Vec3(0.01 * double(i), 0, 0);
                in.raw_rad_s = in.corrected_rad_s + in.bias_rad_s;
                in.sigma_rad_s = Vec3::Constant(1e-4);
                fusion.add(i, in, in.t_ns);  // arrives in real time
            }
            ArraySample s;
            while (fusion.next(s, int64_t(std::llround(t * 1e9)))) out.push_back(s);
        }
    }
    void run(double t0_s, double t1_s) {
        run(
            t0_s, t1_s, [](size_t, double) { return 0.0; }, [](size_t, double) { return true; });
    }
};
}  // namespace

TEST_CASE("array: members at different rates meet on the slowest one's grid, each slot once", "[array]") {
    Rig rig({1e-3, 1e-3, 1e-3}, {200, 100, 400});
    rig.run(0, 10);
    // 10 s at 100 Hz, less the slots still waiting for the members at the end.
    CHECK(rig.out.size() >= 990);
    CHECK(rig.out.size() <= 1000);
    for (size_t k = 1; k < rig.out.size(); ++k) CHECK(rig.out[k].t_ns - rig.out[k - 1].t_ns == 10'000'000);
    CHECK(rig.out.back().contributors == 3);
    // Corrected = raw - bias holds for the fused sample too, and the bias is the members' weighted mean.
    const ArraySample& s = rig.out.back();
    CHECK((s.raw_rad_s - s.bias_rad_s - s.corrected_rad_s).norm() < 1e-12);
    // Block means of 2, 1 and 4 samples: per-slot variances 1/2, 1 and 1/4, so weights 2/7, 1/7 and 4/7.
    CHECK(rig.fusion.member(0).weight == Approx(2.0 / 7).epsilon(0.15));
    CHECK(rig.fusion.member(2).weight == Approx(4.0 / 7).epsilon(0.15));
    CHECK(s.bias_rad_s.x() == Approx(0.01 * 1 / 7 + 0.02 * 4 / 7).epsilon(0.1));
    // sigma = sqrt(sum w^2 sigma^2), the members' bias errors independent.
    CHECK(s.sigma_rad_s.x() == Approx(1e-4 * std::sqrt(4.0 + 1 + 16) / 7).epsilon(0.1));
}

TEST_CASE("array: inverse-variance weights, learned from the members' noise", "[array]") {
    Rig rig({1e-3, 1e-3, 2e-3}, {100, 100, 100});
    rig.run(0, 30);
    const double w0 = rig.fusion.member(0).weight, w2 = rig.fusion.member(2).weight;
    CHECK(w0 + rig.fusion.member(1).weight + w2 == Approx(1.0));
    CHECK(w2 / w0 == Approx(0.25).epsilon(0.15));
    CHECK(rig.fusion.member(2).noise_rad_s == Approx(2e-3).epsilon(0.15));
    ArrayOptions equal;
    equal.auto_weights = false;
    Rig flat({1e-3, 1e-3, 2e-3}, {100, 100, 100}, equal);
    flat.run(0, 5);
    CHECK(flat.fusion.member(2).weight == Approx(1.0 / 3));
}

TEST_CASE("array: a member with a bias step is excluded within a second and taken back when it agrees again",
          "[array]") {
    Rig rig({1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3}, std::vector<double>(6, 120.0));
    const auto step = [](size_t i, double t) { return i == 2 && t >= 20 && t < 40 ? 5e-3 : 0.0; };
    const auto alive = [](size_t, double) { return true; };
    rig.run(0, 20, step, alive);
    CHECK(rig.fusion.healthy() == 6);  // no false alarm in 20 s of six members
    CHECK(rig.fusion.member(2).exclusions == 0);
    rig.run(20, 40, step, alive);
    const auto& m = rig.fusion.member(2);
    REQUIRE(m.exclusions == 1);
    CHECK(m.health == MemberHealth::Disagrees);
    CHECK(m.weight == 0);
    const double after_s = double(m.excluded_at_ns) * 1e-9 - 20;
    INFO("excluded " << after_s << " s after the step");
    CHECK(after_s > 0);
    CHECK(after_s <= 1.0);
    // Meanwhile the others' fusion is not pulled: the served rate stays near zero.
    double worst = 0;
    for (size_t k = rig.out.size() - 500; k < rig.out.size(); ++k)
        worst = std::max(worst, rig.out[k].corrected_rad_s.cwiseAbs().maxCoeff());
    CHECK(worst < 2.5e-3);
    size_t changed = 99;
    CHECK(rig.fusion.take_health_change(changed));
    CHECK(changed == 2);
    rig.run(40, 45, step, alive);
    CHECK(rig.fusion.member(2).health == MemberHealth::Healthy);
    CHECK(rig.fusion.healthy() == 6);
}

TEST_CASE("array: a member that stops never blocks the others, and is marked no-data", "[array]") {
    Rig rig({1e-3, 1e-3, 1e-3}, {100, 100, 100});
    const auto none = [](size_t, double) { return 0.0; };
    rig.run(0, 5, none, [](size_t i, double t) { return i != 1 || t < 2; });
    CHECK(rig.out.size() >= 480);  // served on after member 1 stopped at 2 s
    CHECK(rig.fusion.member(1).health == MemberHealth::NoData);
    CHECK(rig.out.back().contributors == 2);
    CHECK(rig.fusion.member(1).weight == 0);
    CHECK(rig.fusion.member(0).weight == Approx(0.5).epsilon(0.2));
    // Back: it must agree for a while before it counts again.
    rig.run(5, 8);
    CHECK(rig.fusion.member(1).health == MemberHealth::Healthy);
}

TEST_CASE("array: a bursty member holds the grid while it delivers, so bursts do not exclude it", "[array]") {
    ArrayFusion f(ArrayOptions{}, 2, 100);
    // Member 0 sends 3 s of samples at once; member 1 follows 10 ms later with the same 3 s.
    const auto send = [&](size_t m, int64_t now_ns) {
        for (int k = 0; k < 300; ++k) {
            ArrayMemberInput in;
            in.t_ns = int64_t(k) * 10'000'000 + 5'000'000;
            in.sigma_rad_s = Vec3::Constant(1e-4);
            f.add(m, in, now_ns);
        }
    };
    ArraySample s;
    send(0, 0);
    CHECK_FALSE(f.next(s, 1'000'000));  // member 1 has not sent yet, and may still
    send(1, 10'000'000);
    int served = 0;
    while (f.next(s, 11'000'000)) {
        CHECK(s.contributors == 2);
        ++served;
    }
    CHECK(served == 299);  // the last slot waits for what comes after it
    CHECK(f.member(1).health == MemberHealth::Healthy);
    CHECK(f.member(1).exclusions == 0);
}

TEST_CASE("array: a stuck member (no noise) cannot take the weight, and is excluded once it departs", "[array]") {
    Rig rig({1e-3, 1e-3, 1e-3, 1e-9}, {100, 100, 100, 100});
    // The stuck one reads its turn-on value: corrected 0 while still, then the others rotate.
    const auto motion = [](size_t i, double t) { return i != 3 && t >= 10 ? 0.5 : 0.0; };
    rig.run(0, 10, motion, [](size_t, double) { return true; });
    CHECK(rig.fusion.member(3).weight < 0.45);  // floored at half the others' variance: 2 / (2 + 3)
    rig.run(10, 12, motion, [](size_t, double) { return true; });
    CHECK(rig.fusion.member(3).health == MemberHealth::Disagrees);
    CHECK(rig.out.back().corrected_rad_s.x() == Approx(0.5).margin(0.01));  // the three rotating serve
}

TEST_CASE("the array's still vote: any voting member's motion holds, excluded members have no vote", "[array]") {
    const int64_t s = 1000000000;
    ArrayStillVote vote(3, 0.5, 1);
    CHECK_FALSE(vote.moving(0));
    vote.set_member(1, true, 10 * s);
    CHECK(vote.moving(10 * s));
    vote.set_member(1, false, 10 * s + s / 4);
    CHECK(vote.moving(10 * s + s / 4));    // held
    CHECK_FALSE(vote.moving(10 * s + s));  // and released after hold_s
    vote.set_member(2, true, 12 * s);
    vote.set_voting(2, false);  // excluded: no vote
    CHECK_FALSE(vote.moving(12 * s));
    ArrayStillVote two_needed(3, 0.5, 2);
    two_needed.set_member(0, true, s);
    CHECK_FALSE(two_needed.moving(s));
    two_needed.set_member(2, true, s + s / 10);
    CHECK(two_needed.moving(s + s / 10));
}
