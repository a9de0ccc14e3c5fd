#include "drivers/sim_source.h"

#include <sys/eventfd.h>
#include <sys/timerfd.h>
#include <time.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "drivers/clock.h"

namespace gyrod {

namespace {
Result<Vec3> parse_vec3(SourceUri& uri, std::string_view key) {
    auto s = uri.get_string(key, "");
    if (!s.ok()) return s.error();
    Vec3 v = Vec3::Zero();
    if (s->empty()) return v;
    // x:y:z, colon-separated because commas separate URI items.
    std::string_view rest = *s;
    for (int i = 0; i < 3; ++i) {
        const size_t c = rest.find(':');
        if (!parse_double(rest.substr(0, c), v[i]) || (i < 2 && c == std::string_view::npos) ||
            (i == 2 && c != std::string_view::npos))
            return make_error(EINVAL, "source '" + uri.text() + "': " + std::string(key) + " wants X:Y:Z");
        rest = c == std::string_view::npos ? std::string_view{} : rest.substr(c + 1);
    }
    return v;
}
}  // namespace

Result<SimConfig> sim_config_from_uri(SourceUri& uri, SimPacing* pacing_out) {
    SimConfig c;
    if (!uri.path().empty())
        return make_error(EINVAL, "source '" + uri.text() + "': sim: takes only key=value options, not '" +
                                      uri.path() + "'");
    if (!uri.positional().empty())
        return make_error(EINVAL, "source '" + uri.text() + "': unexpected '" + uri.positional()[0] + "'");
#define GYROD_TAKE(expr, target)            \
    do {                                    \
        auto r_ = (expr);                   \
        if (!r_.ok()) return r_.error();    \
        target = *r_;                       \
    } while (0)
    GYROD_TAKE(uri.get_string("device", "sim0"), c.device);
    GYROD_TAKE(uri.get_int("seed", 1, 0, (1ll << 62)), c.seed);
    GYROD_TAKE(uri.get_int("boot", 0, 0, 1 << 30), c.boot);
    GYROD_TAKE(uri.get_double("rate", 200, 10, 8000), c.rate_hz);
    SimPacing pacing;
    GYROD_TAKE(uri.get_double("speed", 1, 0, 1000), pacing.speed);
    long long fifo = 1;
    GYROD_TAKE(uri.get_int("fifo", 1, 1, 1000), fifo);
    pacing.fifo_samples = int(fifo);
    std::string scenario;
    GYROD_TAKE(uri.get_string("scenario", "boot-still"), scenario);
    auto sc = parse_scenario(scenario);
    if (!sc.ok()) return make_error(EINVAL, "source '" + uri.text() + "': " + sc.error().message);
    c.scenario = *sc;
    auto& e = c.error;
    GYROD_TAKE(uri.get_double("noise", e.arw_rad_s_sqrt_hz, 0, 1), e.arw_rad_s_sqrt_hz);
    GYROD_TAKE(uri.get_double("bi", e.bias_instability_rad_s, 0, 1), e.bias_instability_rad_s);
    GYROD_TAKE(uri.get_double("rrw", e.rrw_rad_s_sqrt_s, 0, 1), e.rrw_rad_s_sqrt_s);
    GYROD_TAKE(uri.get_double("quant", e.quantization_rad, 0, 1), e.quantization_rad);
    GYROD_TAKE(uri.get_double("repeat", e.turn_on_repeatability_rad_s, 0, 1), e.turn_on_repeatability_rad_s);
    GYROD_TAKE(uri.get_double("spread", e.device_bias_spread_rad_s, 0, 1), e.device_bias_spread_rad_s);
    GYROD_TAKE(uri.get_double("temp_slope", e.temp_slope_rad_s_per_c, -1, 1), e.temp_slope_rad_s_per_c);
    GYROD_TAKE(uri.get_double("warmup", c.temp_warmup_c, -50, 50), c.temp_warmup_c);
    GYROD_TAKE(parse_vec3(uri, "sf"), e.scale_factor);
    GYROD_TAKE(parse_vec3(uri, "ma"), e.misalignment_rad);
    long long accel = 1, temp = 1;
    GYROD_TAKE(uri.get_int("accel", 1, 0, 1), accel);
    GYROD_TAKE(uri.get_int("temp", 1, 0, 1), temp);
#undef GYROD_TAKE
    c.with_accel = accel != 0;
    c.with_temp = temp != 0;
    if (auto st = uri.finish(); !st.ok()) return st.error();
    if (auto st = validate(c); !st.ok()) return make_error(EINVAL, "source '" + uri.text() + "': " + st.error().message);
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
