// CNN: backprop against finite differences for every layer, weight-file
// round trip and rejection, no allocation in inference after load.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <new>

#include "model/base/rng.h"
#include "model/cnn.h"
#include "model/lab/cnn_train.h"
#include "model/lab/weights_file.h"
#include "support/alloc_counter.h"

using namespace gyrod;

namespace {
CnnInput random_input(const CnnArch& arch, Rng& rng, double seconds = 2.0, double rate = 100.0) {
    std::vector<Vec3> w(size_t(seconds * rate));
    for (auto& v : w) v = Vec3(0.01 + rng.normal(0, 0.01), -0.02 + rng.normal(0, 0.01), rng.normal(0, 0.01));
    w[w.size() / 3] += Vec3(0.3, 0, 0);  // an outlier so max-pool paths are exercised
    CnnInput in;
    in.x.assign(size_t(3 * int(seconds * arch.model_rate_hz)), 0.0);
    std::vector<double> scratch;
    REQUIRE(cnn_prepare(arch, w, rate, in, scratch));
    return in;
}

double loss_of(const CnnParams& p, const CnnInput& in, const Vec3& target) {
    CnnWorkspace ws;
    ws.reserve(p.arch, in.length);
    CnnOutput o;
    cnn_forward(p, in, ws, o);
    Vec3 dc, dv;
    // The trainer's loss holds e fixed inside the NLL; for the check use the
    // loss whose exact gradient backprop computes: sum(e^2) + sum(0.5 v) + 0.5 e0^2 exp(-v).
    double l = 0;
    for (int a = 0; a < 3; ++a) {
        const double e = o.correction[a] - target[a];
        l += e * e + 0.5 * o.log_var[a] + 0.5 * 0.25 * std::exp(-o.log_var[a]);
    }
    return l;
}
}  // namespace

TEST_CASE("backprop matches finite differences for every tensor", "[cnn][gradient]") {
    Rng rng(61);
    CnnParams p;
    p.arch.c1 = 4;
    p.arch.c2 = 5;
    p.arch.hidden = 6;
    p.init_random(62);
    for (auto& [n, t] : p.tensors())
        for (double& v : *t) v += rng.normal(0, 0.1);  // heads away from zero so every path carries gradient
    const CnnInput in = random_input(p.arch, rng);
    const Vec3 target(0.3, -0.2, 0.1);

    CnnWorkspace ws;
    ws.reserve(p.arch, in.length);
    CnnOutput o;
    cnn_forward(p, in, ws, o);
    Vec3 dc, dv;
    for (int a = 0; a < 3; ++a) {
        dc[a] = 2 * (o.correction[a] - target[a]);
        dv[a] = 0.5 - 0.5 * 0.25 * std::exp(-o.log_var[a]);
    }
    CnnParams g = p;
    for (auto& [n, t] : g.tensors()) std::fill(t->begin(), t->end(), 0.0);
    cnn_backward(p, in, ws, dc, dv, g);

    auto pt = p.tensors();
    auto gt = g.tensors();
    for (size_t k = 0; k < pt.size(); ++k) {
        auto& P = *pt[k].second;
        double worst = 0;
        for (size_t i = 0; i < P.size(); i += std::max<size_t>(1, P.size() / 40)) {
            const double keep = P[i], h = 1e-6;
            P[i] = keep + h;
            const double lp = loss_of(p, in, target);
            P[i] = keep - h;
            const double lm = loss_of(p, in, target);
            P[i] = keep;
            const double num = (lp - lm) / (2 * h), ana = (*gt[k].second)[i];
            worst = std::max(worst, std::abs(num - ana) / std::max(1e-4, std::abs(num) + std::abs(ana)));
        }
        INFO("tensor " << pt[k].first);
        CHECK(worst < 1e-4);
    }
}

TEST_CASE("an untrained network is the plain mean with its own sigma", "[cnn]") {
    Rng rng(63);
    CnnParams p;
    p.init_shapes();  // all zero
    CnnModel m(p, {});
    std::vector<Vec3> w(400);
    for (auto& v : w) v = Vec3(0.05 + rng.normal(0, 0.01), rng.normal(0, 0.01), rng.normal(0, 0.01));
    WindowEstimate e;
    REQUIRE(m.estimate(w, 200.0, e));
    const WindowEstimate mean = estimate_mean(w);
    CHECK((e.bias_rad_s - mean.bias_rad_s).norm() < 1e-12);
    CHECK(e.sigma_rad_s.x() == Approx(mean.sigma_rad_s.x()).epsilon(0.15));
    // Out of range: too short, rate below the model rate.
    CHECK_FALSE(m.estimate(std::span<const Vec3>(w.data(), 20), 200.0, e));
    CHECK_FALSE(m.estimate(w, 20.0, e));
}

TEST_CASE("the fixed gate: clean noise is the plain mean exactly, a tap or a bump opens it", "[cnn][gate]") {
    Rng rng(64);
    CnnParams p;
    p.init_random(65);
    for (auto& [n, t] : p.tensors())
        for (double& v : *t) v += rng.normal(0, 0.3);  // a network that would correct anything
    CnnModel m(p, {});
    int opened = 0;
    for (int k = 0; k < 200; ++k) {
        std::vector<Vec3> w(size_t(rng.uniform() < 0.5 ? 200 : 2000));
        for (auto& v : w) v = Vec3(0.02 + rng.normal(0, 0.01), rng.normal(0, 0.01), -0.01 + rng.normal(0, 0.01));
        WindowEstimate e;
        REQUIRE(m.estimate(w, 200.0, e));
        opened += m.last_disturbed() ? 1 : 0;
        if (!m.last_disturbed()) {
            const WindowEstimate mean = estimate_mean(w);
            CHECK(e.bias_rad_s == mean.bias_rad_s);
            CHECK(e.sigma_rad_s == mean.sigma_rad_s);
        }
    }
    CHECK(opened <= 2);  // white noise: the gate stays shut
    std::vector<Vec3> tap(400), bump(400);
    for (auto& v : tap) v = Vec3(rng.normal(0, 0.01), rng.normal(0, 0.01), rng.normal(0, 0.01));
    bump = tap;
    for (int i = 100; i < 110; ++i) tap[size_t(i)].x() += 2.0 * std::sin(kPi * (i - 100) / 10.0);
    for (int i = 200; i < 240; ++i) bump[size_t(i)].y() += 0.1;
    WindowEstimate e;
    REQUIRE(m.estimate(tap, 200.0, e));
    CHECK(m.last_disturbed());
    REQUIRE(m.estimate(bump, 200.0, e));
    CHECK(m.last_disturbed());
}

TEST_CASE("weight files round-trip, and wrong, truncated or corrupt files are refused", "[cnn]") {
    CnnParams p;
    p.init_random(64);
    CnnMetadata meta;
    meta.training_command = "gyro-train --seed 64";
    meta.seed = 64;
    CnnModel m(p, meta);
    const std::string text = m.serialize();
    auto back = CnnModel::parse(text);
    REQUIRE(back.ok());
    CHECK(back->params().fc1_w == p.fc1_w);
    CHECK(back->metadata().training_command == "gyro-train --seed 64");
    auto bad = [](std::string t) {
        auto r = CnnModel::parse(t);
        return r.ok() ? std::string() : r.error().message;
    };
    CHECK(bad(text.substr(0, text.size() / 2)).find("truncated") != std::string::npos);
    std::string flipped = text;
    flipped[flipped.find("fc1_b") + 12] ^= 1;
    CHECK(bad(flipped).find("checksum") != std::string::npos);
    CHECK(bad(R"({"format":"other"})").find("not a gyrod-cnn") != std::string::npos);
    CHECK_FALSE(load_weights("/nonexistent/weights.json").ok());
}

TEST_CASE("inference allocates nothing after load", "[cnn][alloc]") {
    CnnParams p;
    p.init_random(65);
    CnnModel m(p, {});
    Rng rng(66);
    std::vector<Vec3> w(2000);  // 10 s at 200 Hz
    for (auto& v : w) v = Vec3(rng.normal(0, 0.01), rng.normal(0, 0.01), rng.normal(0, 0.01));
    WindowEstimate e;
    REQUIRE(m.estimate(w, 200.0, e));  // warm
    const long before = test::allocation_count();
    for (int i = 0; i < 20; ++i) REQUIRE(m.estimate(w, 200.0, e));
    CHECK(test::allocation_count() - before == 0);
}

TEST_CASE("weight files with fields of the wrong type are errors, never exceptions", "[cnn]") {
    for (const char* text : {R"({"format":5})", R"({"format":"gyrod-cnn","crc32":7})", R"({"format":["x"]})"}) {
        INFO(text);
        REQUIRE_NOTHROW(CnnModel::parse(text));
        CHECK_FALSE(CnnModel::parse(text).ok());
    }
}
