// Stationarity detector and calibrator acceptance over a scenario set.
#include <catch2/catch.hpp>
#include <cmath>
#include <deque>

#include "model/calibrator.h"
#include "model/gyro_sim.h"

using namespace gyrod;

namespace {
// Still periods, rotations from 0.05 to 5 rad/s, taps, vibration and slow
// rotation (about a horizontal axis, above the accel drift floor).
const char* kScenario =
    "still:12+rotate:2:0.05:x+still:12+rotate:2:5:y+still:12+tap:0.05:3:z+still:12+"
    "vib:3:0.2:15:x+still:12+slow:6:0.05:x+still:12+rotate:1:0.5:xyz+still:12+tap:0.08:-1:y+still:12+"
    "rotate:2:1.5:z+still:12";

SimConfig scenario_device(uint64_t seed) {
    SimConfig c;
    c.seed = seed;
    c.rate_hz = 200;
    auto sc = parse_scenario(kScenario);
    REQUIRE(sc.ok());
    c.scenario = *sc;
    return c;
}
}  // namespace

TEST_CASE("the detector scores a per-sample F1 of at least 0.98 over the scenario set", "[sim][detector]") {
    for (uint64_t seed : {41u, 42u, 43u}) {
        SimConfig c = scenario_device(seed);
        GyroSimulator sim(c);
        StationarityDetector det(StationarityOptions{}, c.rate_hz);
        // Decisions are scored at the window centre: the decision made at sample
        // k is about the window ending at k, i.e. samples around k - W/2.
        const size_t lag = size_t(det.window_samples() / 2);
        std::deque<bool> truth_still;
        size_t tp = 0, fp = 0, fn = 0, tn = 0;
        ImuSample s;
        SimTruth t;
        const auto n = size_t(c.scenario.total_s() * c.rate_hz);
        for (size_t i = 0; i < n; ++i) {
            sim.next(s, t);
            truth_still.push_back(!t.moving);
            const StillDecision d = det.update(s);
            if (truth_still.size() <= lag) continue;
            const bool truth = truth_still.front();
            truth_still.pop_front();
            if (i < size_t(2 * c.rate_hz)) continue;  // start-up: the window is filling
            if (d.still && truth)
                ++tp;
            else if (d.still && !truth)
                ++fp;
            else if (!d.still && truth)
                ++fn;
            else
                ++tn;
        }
        const double precision = double(tp) / double(tp + fp), recall = double(tp) / double(tp + fn);
        const double f1 = 2 * precision * recall / (precision + recall);
        INFO("seed " << seed << " precision " << precision << " recall " << recall << " tn " << tn);
        CHECK(f1 >= 0.98);
        CHECK(precision >= 0.995);  // declaring motion still is the costly mistake
    }
}

TEST_CASE("no still block the calibrator accepts overlaps motion above 3 sigma of the noise", "[sim][detector]") {
    for (uint64_t seed : {44u, 45u, 46u}) {
        SimConfig c = scenario_device(seed);
        GyroSimulator sim(c);
        Calibrator cal(CalibratorOptions{}, c.rate_hz);
        const double sigma = c.error.arw_rad_s_sqrt_hz * std::sqrt(c.rate_hz);
        std::vector<std::pair<int64_t, double>> history;  // t_ns, |true rate|
        uint64_t seen_updates = 0, checked = 0;
        ImuSample s;
        SimTruth t;
        const auto n = size_t(c.scenario.total_s() * c.rate_hz);
        for (size_t i = 0; i < n; ++i) {
            sim.next(s, t);
            history.emplace_back(s.t_ns, t.rate_rad_s.cwiseAbs().maxCoeff());
            cal.update(s);
            if (cal.estimate().updates == seen_updates) continue;
            seen_updates = cal.estimate().updates;
            const auto [from, to] = cal.last_committed_span_ns();
            double worst = 0;
            for (const auto& [ts, rate] : history)
                if (ts >= from && ts <= to) worst = std::max(worst, rate);
            INFO("seed " << seed << " block " << from * 1e-9 << ".." << to * 1e-9 << " s");
            CHECK(worst <= 3 * sigma);
            ++checked;
        }
        CHECK(checked > 100);
    }
}

TEST_CASE("accel that stops and comes back neither fakes motion nor blocks stillness afterwards", "[sim][detector]") {
    // A separate accel device (iio accel=) or a phone stream can lose accel for a
    // while; the gyro still says the platform is still.
    SimConfig c;
    c.seed = 44;
    c.rate_hz = 200;
    auto sc = parse_scenario("still:40");
    REQUIRE(sc.ok());
    c.scenario = *sc;
    GyroSimulator sim(c);
    StationarityDetector det(StationarityOptions{}, c.rate_hz);
    ImuSample s;
    SimTruth t;
    int not_still_after_warmup = 0, still_at_end = 0;
    const int n = int(40 * c.rate_hz);
    for (int i = 0; i < n; ++i) {
        sim.next(s, t);
        const double t_s = i / c.rate_hz;
        if ((t_s > 10 && t_s < 13) || (t_s > 20 && t_s < 20.3)) s.has_accel = false;  // two outages
        const StillDecision d = det.update(s);
        if (t_s > 3 && !d.still) ++not_still_after_warmup;
        if (t_s > 35 && d.still) ++still_at_end;
    }
    CHECK(not_still_after_warmup == 0);
    CHECK(still_at_end == int(5 * c.rate_hz) - 1);
}

TEST_CASE("accel readings that arrive late and are held across gyro samples do not fake motion", "[sim][detector]") {
    // A separate accel device read beside the gyro (iio accel=) on a loaded
    // machine: each gyro sample carries the latest accel reading that has
    // arrived, which may be a few samples old and the same as the last one's.
    SimConfig c;
    c.seed = 45;
    c.rate_hz = 200;
    auto sc = parse_scenario("still:60");
    REQUIRE(sc.ok());
    c.scenario = *sc;
    GyroSimulator sim(c);
    StationarityDetector det(StationarityOptions{}, c.rate_hz);
    Rng rng(7);
    std::vector<ImuSample> accel_log;  // every accel reading, by sample index
    int not_still = 0, decisions = 0;
    double lateness_s = 0;
    const int n = int(60 * c.rate_hz);
    for (int i = 0; i < n; ++i) {
        ImuSample s;
        SimTruth t;
        sim.next(s, t);
        accel_log.push_back(s);
        const double t_s = i / c.rate_hz;
        if (i % 200 == 0) lateness_s = rng.uniform(0.0, 0.05);  // load comes and goes
        // The reader drains the accel device once per 20 ms refill: readings older
        // than `lateness` have arrived; the gyro sample gets the latest of them.
        const int refill_end = (i / 4) * 4 + 3;
        const int newest = std::min(i, int(std::floor(refill_end - lateness_s * c.rate_hz)));
        if (newest >= 0 && double(i - newest) / c.rate_hz <= 0.055) {
            s.accel_m_s2 = accel_log[size_t(newest)].accel_m_s2;
            s.accel_t_ns = accel_log[size_t(newest)].t_ns;
        } else {
            s.has_accel = false;
        }
        const StillDecision d = det.update(s);
        if (t_s > 5) {
            ++decisions;
            not_still += !d.still;
        }
    }
    INFO(not_still << " of " << decisions << " decisions after warm-up said moving");
    CHECK(not_still == 0);
}

TEST_CASE("a power-up from rest is still by 0.5 s, its noise learned from the first blocks", "[sim][detector]") {
    // A first boot knows neither noise: each is learned from the first
    // blocks, and a window tested against so noisy an estimate needs the F
    // quantile. Against the chi-square one, a first block that read the noise
    // low made 2.5 % of such boots call their second block moving and serve
    // nothing 0.5 s after power-up, and still windows failed 8.4e-4 of the
    // tests in the first 3 s against the 1e-4 asked for.
    const int boots = 1000;
    int nothing_at_half_s = 0;
    long decisions = 0, false_moving = 0;
    for (int boot = 0; boot < boots; ++boot) {
        SimConfig c;
        c.seed = 777;
        c.boot = uint32_t(boot);
        GyroSimulator sim(c);
        Calibrator cal(CalibratorOptions{}, c.rate_hz, {});
        ImuSample s;
        SimTruth t;
        for (int i = 1; i <= int(3 * c.rate_hz); ++i) {
            sim.next(s, t);
            cal.update(s);
            if (i == int(0.5 * c.rate_hz)) nothing_at_half_s += cal.estimate().state == CalState::Calibrating ? 0 : 1;
            if (!cal.last_decision().ready) continue;
            ++decisions;
            false_moving += cal.last_decision().raw_still ? 0 : 1;
        }
    }
    const double rate = double(false_moving) / double(decisions);
    INFO(nothing_at_half_s << " of " << boots << " boots not calibrating 0.5 s after power-up; " << rate
                           << " of the still windows tested moving");
    CHECK(nothing_at_half_s <= 5);
    CHECK(rate <= 2e-4);
}

TEST_CASE("the white noise the detector learns on still data reads neither high nor low", "[sim][detector]") {
    // 240 still boots of a known noise (1e-2 rad/s per sample at 100 Hz, no
    // random walk). The least of M block variances reads low; its
    // correction once read 6 to 11 % high (sqrt(2 ln M) for a normal's
    // least), which the noise reported and stored carried.
    constexpr double kTimes[] = {0.5, 1, 2, 10};
    double ratio[4] = {}, ratio2_10s = 0, threshold_ratio_10s = 0;
    int n = 0;
    for (int d = 0; d < 40; ++d)
        for (int boot = 0; boot < 6; ++boot) {
            SimConfig c;
            c.seed = 7100 + uint64_t(d);
            c.boot = uint32_t(boot);
            c.rate_hz = 100;
            c.error.arw_rad_s_sqrt_hz = 1e-3;
            c.error.rrw_rad_s_sqrt_s = 0;
            GyroSimulator sim(c);
            Calibrator cal(CalibratorOptions{}, c.rate_hz);
            ImuSample s;
            SimTruth t;
            for (int i = 1, k = 0; k < 4; ++i) {
                sim.next(s, t);
                cal.update(s);
                if (i != int(std::lround(kTimes[k] * c.rate_hz))) continue;
                const double r = cal.detector().gyro_noise_rad_s() / 1e-2;
                ratio[k] += r;
                if (k == 3) ratio2_10s += r * r;
                if (k == 3) threshold_ratio_10s += cal.detector().threshold_gyro_noise_rad_s() / 1e-2;
                ++k;
            }
            ++n;
        }
    const double sd_10s = std::sqrt(ratio2_10s / n - std::pow(ratio[3] / n, 2));
    std::printf(
        "learned noise over the truth: %.3f %.3f %.3f %.3f at 0.5, 1, 2, 10 s (sd %.3f at 10 s); the tests' %.3f at 10 "
        "s\n",
        ratio[0] / n, ratio[1] / n, ratio[2] / n, ratio[3] / n, sd_10s, threshold_ratio_10s / n);
    for (int k = 0; k < 4; ++k) {
        INFO("at " << kTimes[k] << " s");
        CHECK(ratio[k] / n > 0.98);
        CHECK(ratio[k] / n < 1.02);
    }
    // The still tests keep theirs on the high side.
    CHECK(threshold_ratio_10s / n > 1.05);
}
