#include "drivers/sim_source.h"

#include <sys/eventfd.h>
#include <sys/timerfd.h>
#include <time.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "model/base/clock.h"

namespace gyrod {

namespace {
// x:y:z, colon-separated because commas separate URI items.
void take_vec3(SourceUri& uri, std::string_view key, Vec3& out) {
    std::string text;
    uri.take(key, text);
    if (text.empty()) return;
    std::string_view parts[4];
    double v[3];
    if (split_fields(text, ':', parts, 3) != 3 || !parse_double(parts[0], v[0]) || !parse_double(parts[1], v[1]) ||
        !parse_double(parts[2], v[2]))
        return uri.fail(std::string(key) + " wants X:Y:Z");
    out = Vec3(v[0], v[1], v[2]);
}
}  // namespace

Result<SimConfig> sim_config_from_uri(SourceUri& uri, SimPacing* pacing_out) {
    SimConfig c;
    if (!uri.path().empty()) return uri.error("sim: takes only key=value options, not '" + uri.path() + "'");
    uri.take("device", c.device);
    uri.take("seed", c.seed, uint64_t(1) << 62);
    long long boot = c.boot;
    uri.take("boot", boot, 0, 1 << 30);
    c.boot = uint32_t(boot);
    uri.take("rate", c.rate_hz, 10, 8000);
    SimPacing pacing;
    uri.take("speed", pacing.speed, 0, 1000);
    uri.take("fifo", pacing.fifo_samples, 1, 1000);
    std::string scenario = "boot-still";
    uri.take("scenario", scenario);
    auto& e = c.error;
    uri.take("noise", e.arw_rad_s_sqrt_hz, 0, 1);
    uri.take("bi", e.bias_instability_rad_s, 0, 1);
    uri.take("rrw", e.rrw_rad_s_sqrt_s, 0, 1);
    uri.take("quant", e.quantization_rad, 0, 1);
    uri.take("repeat", e.turn_on_repeatability_rad_s, 0, 1);
    uri.take("spread", e.device_bias_spread_rad_s, 0, 1);
    uri.take("temp_slope", e.temp_slope_rad_s_per_c, -1, 1);
    uri.take("transient", e.transient_rad_s, 0, 1);
    uri.take("transient_tau", e.transient_tau_s, 0.001, 600);
    std::string shape = "exp";
    uri.take("transient_shape", shape);
    uri.take("transient_onset", e.transient_onset_s, 0, 600);
    uri.take("transient_duration", e.transient_duration_s, 0.001, 600);
    uri.take("warmup", c.temp_warmup_c, -50, 50);
    take_vec3(uri, "sf", e.scale_factor);
    take_vec3(uri, "ma", e.misalignment_rad);
    uri.take("accel", c.with_accel);
    uri.take("temp", c.with_temp);
    if (auto st = uri.finish(); !st.ok()) return st.error();
    auto parsed_shape = parse_transient_shape(shape);
    if (!parsed_shape.ok()) return parsed_shape.error();
    e.transient_shape = *parsed_shape;
    auto sc = parse_scenario(scenario);
    if (!sc.ok()) return uri.error(sc.error().message);
    c.scenario = *sc;
    if (auto st = validate(c); !st.ok()) return uri.error(st.error().message);
    if (pacing_out) *pacing_out = pacing;
    return c;
}

SimSource::SimSource(const SimConfig& config, SimPacing pacing, std::string uri)
    : sim_(config), pacing_(pacing), uri_(std::move(uri)) {
    device_id_ = "sim-" + config.device + "-s" + std::to_string(config.seed);
}

Status SimSource::open() {
    start_ns_ = monotonic_ns();
    sim_.set_t0_ns(start_ns_);
    if (pacing_.speed == 0) {
        // Always readable: the loop pulls as fast as it can.
        fd_.reset(::eventfd(1, EFD_NONBLOCK | EFD_CLOEXEC));
        if (!fd_.valid()) return make_error(errno, std::string("sim: eventfd: ") + std::strerror(errno));
        return Ok{};
    }
    fd_.reset(::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC));
    if (!fd_.valid()) return make_error(errno, std::string("sim: timerfd_create: ") + std::strerror(errno));
    // Wake once per FIFO batch, but at most once a millisecond.
    const double period_s = std::max(double(pacing_.fifo_samples) / (sim_.config().rate_hz * pacing_.speed), 1e-3);
    itimerspec its{};
    its.it_interval.tv_sec = time_t(period_s);
    its.it_interval.tv_nsec = long((period_s - double(its.it_interval.tv_sec)) * 1e9);
    its.it_value = its.it_interval;
    if (::timerfd_settime(fd_.get(), 0, &its, nullptr) != 0)
        return make_error(errno, std::string("sim: timerfd_settime: ") + std::strerror(errno));
    return Ok{};
}

Result<size_t> SimSource::read(std::span<Sample> out) {
    if (!fd_.valid()) return make_error(EBADF, "sim: not open");
    size_t want = out.size();
    if (pacing_.speed != 0) {
        uint64_t expirations = 0;
        (void)!::read(fd_.get(), &expirations, sizeof expirations);  // drain; time decides the count
        const double elapsed_s = double(monotonic_ns() - start_ns_) * 1e-9 * pacing_.speed;
        // Samples whose time has come, released in whole FIFO batches.
        const auto fifo = uint64_t(pacing_.fifo_samples);
        const auto due = (uint64_t(elapsed_s * sim_.config().rate_hz) + 1) / fifo * fifo;
        const uint64_t have = sim_.index();
        want = due > have ? std::min<uint64_t>(want, due - have) : 0;
    }
    for (size_t i = 0; i < want; ++i) {
        out[i].seq = sim_.index();
        sim_.next(out[i], truth_);
    }
    return want;
}

}  // namespace gyrod
