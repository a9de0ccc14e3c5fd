// The array's one still decision: three members on one platform. Two are IMUs
// whose accelerometers see gravity turn in a slow tilt; the third is a noisy
// gyro-only part that cannot tell the tilt's rate from its bias.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>

#include "model/array_fusion.h"
#include "model/calibrator.h"
#include "model/gyro_sim.h"

using namespace gyrod;

namespace {
struct Outcome {
    double noisy_error_rad_s = 0;  // the noisy member's bias error at the end, largest axis (rad/s)
    double noisy_still_s = 0;      // still time it committed
    bool vetoed_ever = false;
};

Outcome run(bool joint, uint64_t seed) {
    auto sc = parse_scenario("still:3+slow:6:0.004:x+still:1e9");
    REQUIRE(sc.ok());
    const double noise[3] = {1.5e-3, 5e-4, 5e-4};  // member 0 cannot see 3 mrad/s in its own noise
    std::vector<GyroSimulator> sims;
    std::vector<Calibrator> cals;
    for (int k = 0; k < 3; ++k) {
        SimConfig c;
        c.device = "member" + std::to_string(k);
        c.seed = seed;
        c.scenario = *sc;
        c.with_accel = k != 0;
        c.error.arw_rad_s_sqrt_hz = noise[k];
        c.error.bias_instability_rad_s = 0;
        c.error.rrw_rad_s_sqrt_s = 0;
        sims.emplace_back(c);
        CalibratorOptions o;
        o.stationarity.gyro_noise_rad_s = noise[k] * std::sqrt(c.rate_hz);
        cals.emplace_back(o, c.rate_hz);
    }
    const ArrayOptions ao;
    ArrayStillVote vote(3, ao.motion_hold_s, ao.motion_votes);
    Outcome out;
    ImuSample s;
    SimTruth t[3];
    for (int i = 0; i < int(12 * 200.0); ++i) {
        for (int k = 0; k < 3; ++k) {
            sims[size_t(k)].next(s, t[k]);
            cals[size_t(k)].update(s);
            const StillDecision& d = cals[size_t(k)].last_decision();
            vote.set_member(size_t(k), d.ready && !d.own_still, s.t_ns);
        }
        const bool veto = joint && vote.moving(s.t_ns);
        out.vetoed_ever = out.vetoed_ever || veto;
        for (auto& c : cals) c.set_motion_veto(veto);
    }
    const BiasEstimate& e = cals[0].estimate();
    out.noisy_error_rad_s = (e.bias_rad_s - t[0].bias_rad_s).cwiseAbs().maxCoeff();
    out.noisy_still_s = e.still_s;
    return out;
}
}  // namespace

TEST_CASE("one still decision for the array keeps a slow tilt out of the member that cannot see it", "[sim][array]") {
    double se_alone = 0, se_joint = 0, still_alone = 0, still_joint = 0;
    const int runs = 12;
    for (int r = 0; r < runs; ++r) {
        const Outcome alone = run(false, uint64_t(100 + r)), joint = run(true, uint64_t(100 + r));
        CHECK(joint.vetoed_ever);
        se_alone += alone.noisy_error_rad_s * alone.noisy_error_rad_s;
        se_joint += joint.noisy_error_rad_s * joint.noisy_error_rad_s;
        still_alone += alone.noisy_still_s / runs;
        still_joint += joint.noisy_still_s / runs;
    }
    const double rms_alone = std::sqrt(se_alone / runs), rms_joint = std::sqrt(se_joint / runs);
    std::printf(
        "gyro-only member after a 6 s tilt at 4 mrad/s, %d runs: alone %.3f mrad/s RMS off (%.1f s still), "
        "with the array's decision %.3f mrad/s (%.1f s still)\n",
        runs, rms_alone * 1e3, still_alone, rms_joint * 1e3, still_joint);
    CHECK(still_joint < still_alone - 3.0);  // the tilt's seconds were not taken in
    CHECK(rms_joint < 0.7 * rms_alone);
}
