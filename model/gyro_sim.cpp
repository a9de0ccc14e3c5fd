#include "model/gyro_sim.h"

#include "model/base/text.h"

#include <Eigen/Geometry>
#include <cerrno>
#include <cmath>

namespace gyrod {
namespace {

bool to_axis(std::string_view s, Vec3& axis) {
    if (s == "x")
        axis = Vec3::UnitX();
    else if (s == "y")
        axis = Vec3::UnitY();
    else if (s == "z")
        axis = Vec3::UnitZ();
    else if (s == "xy")
        axis = Vec3(1, 1, 0).normalized();
    else if (s == "xyz")
        axis = Vec3(1, 1, 1).normalized();
    else
        return false;
    return true;
}

std::string_view preset(std::string_view name) {
    if (name == "boot-still") return "still:1e9";
    if (name == "boot-moving") return "rotate:3:0.8:z+still:1e9";
    if (name == "taps") return "still:3+tap:0.05:3:x+still:3+tap:0.05:-2:y+still:1e9";
    if (name == "vibration") return "vib:5:0.05:25:xyz+still:1e9";
    if (name == "slow") return "slow:10:0.002:z+still:1e9";
    if (name == "mixed")
        return "still:4+rotate:2:0.5:z+still:3+tap:0.04:4:x+still:3+vib:2:0.2:15:y+"
               "still:3+rotate:1:3:xyz+still:4+slow:4:0.05:x+still:1e9";
    return {};
}

}  // namespace

double Scenario::total_s() const {
    double t = 0;
    for (const auto& s : segments) t += s.duration_s;
    return t;
}

Result<Scenario> parse_scenario(std::string_view text) {
    Scenario sc;
    if (text.empty()) return sc;
    if (auto p = preset(text); !p.empty()) text = p;
    for (std::string_view part : split(text, '+')) {
        auto f = split(part, ':');
        Segment seg;
        auto bad = [&](const char* why) {
            return make_error(EINVAL, "scenario segment '" + std::string(part) + "': " + why);
        };
        if (!parse_double(f.size() > 1 ? f[1] : "", seg.duration_s) || seg.duration_s <= 0)
            return bad("needs a positive duration in seconds, e.g. still:3");
        const std::string_view kind = f[0];
        size_t want = 2;
        if (kind == "still") {
            seg.kind = SegmentKind::Still;
        } else if (kind == "rotate" || kind == "slow" || kind == "tap") {
            seg.kind = kind == "rotate" ? SegmentKind::Rotate
                       : kind == "slow" ? SegmentKind::SlowRotate
                                        : SegmentKind::Tap;
            want = 4;
            if (f.size() != 4) return bad("expected KIND:SECONDS:RATE_RAD_S:AXIS");
            if (!parse_double(f[2], seg.rate_rad_s)) return bad("rate is not a number");
            if (!to_axis(f[3], seg.axis)) return bad("axis must be x, y, z, xy or xyz");
        } else if (kind == "vib") {
            seg.kind = SegmentKind::Vibration;
            want = 5;
            if (f.size() != 5) return bad("expected vib:SECONDS:AMPLITUDE_RAD_S:FREQ_HZ:AXIS");
            if (!parse_double(f[2], seg.rate_rad_s)) return bad("amplitude is not a number");
            if (!parse_double(f[3], seg.freq_hz) || seg.freq_hz <= 0) return bad("frequency must be positive");
            if (!to_axis(f[4], seg.axis)) return bad("axis must be x, y, z, xy or xyz");
        } else {
            return bad(
                "unknown kind (still, rotate, slow, tap, vib) or preset "
                "(boot-still, boot-moving, taps, vibration, slow, mixed)");
        }
        if (f.size() != want) return bad("wrong number of fields");
        sc.segments.push_back(seg);
    }
    return sc;
}

Result<TransientShape> parse_transient_shape(std::string_view name) {
    if (name == "exp") return TransientShape::Exponential;
    if (name == "bump") return TransientShape::Bump;
    if (name == "step") return TransientShape::Step;
    return make_error(EINVAL, "sim transient shape '" + std::string(name) + "' is not one of exp, bump, step");
}

double transient_shape_factor(TransientShape shape, double onset_s, double duration_s, double tau_s, double t_s) {
    switch (shape) {
        case TransientShape::Exponential: return t_s < 50 * tau_s ? std::exp(-t_s / tau_s) : 0.0;
        case TransientShape::Bump: {
            const double x = (t_s - onset_s) / duration_s;
            return x > 0 && x < 1 ? 0.5 * (1.0 - std::cos(2.0 * kPi * x)) : 0.0;
        }
        case TransientShape::Step: {
            const double after = t_s - onset_s - duration_s;
            if (t_s < onset_s) return 0.0;
            if (after <= 0) return 1.0;
            return after < 50 * tau_s ? std::exp(-after / tau_s) : 0.0;
        }
    }
    return 0.0;
}

double GyroSimulator::transient_factor(double t_s) const {
    return transient_shape_factor(cfg_.error.transient_shape, transient_onset_s_, transient_duration_s_,
                                  transient_tau_s_, t_s);
}

Status validate(const SimConfig& c) {
    if (!(c.rate_hz >= 10.0 && c.rate_hz <= 8000.0))
        return make_error(EINVAL, "sim rate " + std::to_string(c.rate_hz) + " Hz is outside 10..8000 Hz");
    const auto& e = c.error;
    for (double v :
         {e.arw_rad_s_sqrt_hz, e.bias_instability_rad_s, e.rrw_rad_s_sqrt_s, e.quantization_rad,
          e.device_bias_spread_rad_s, e.turn_on_repeatability_rad_s, e.accel_noise_m_s2_sqrt_hz, e.transient_rad_s})
        if (!(v >= 0.0 && std::isfinite(v))) return make_error(EINVAL, "sim noise parameters must be finite and >= 0");
    if (!(e.flicker_tau_min_s > 0 && e.flicker_tau_max_s > e.flicker_tau_min_s && e.flicker_terms >= 2))
        return make_error(EINVAL, "sim flicker time constants are inconsistent");
    if (!(e.transient_tau_s > 0 && e.transient_tau_s <= 600))
        return make_error(EINVAL, "sim transient time constant must be in (0, 600] s");
    if (!(e.transient_onset_s >= 0 && e.transient_onset_s <= 600 && e.transient_duration_s > 0 &&
          e.transient_duration_s <= 600))
        return make_error(EINVAL, "sim transient onset must be in [0, 600] s and its duration in (0, 600] s");
    return Ok{};
}

GyroSimulator::GyroSimulator(const SimConfig& config) : cfg_(config), dt_s_(1.0 / config.rate_hz) {
    const GyroErrorModel& e = cfg_.error;
    const uint64_t device_seed = mix_seed(hash_name(cfg_.device), cfg_.seed);
    Rng device_rng(device_seed);
    for (int i = 0; i < 3; ++i) device_mean_bias_[i] = device_rng.normal(0.0, e.device_bias_spread_rad_s);
    for (int i = 0; i < 3; ++i) tilt_[i] = i < 2 ? device_rng.uniform(-cfg_.max_tilt_rad, cfg_.max_tilt_rad) : 0.0;

    Rng boot_rng(mix_seed(device_seed, 0x1000 + cfg_.boot));
    for (int i = 0; i < 3; ++i)
        turn_on_bias_[i] = device_mean_bias_[i] + boot_rng.normal(0.0, e.turn_on_repeatability_rad_s);
    noise_rng_.reseed(mix_seed(device_seed, 0x2000000 + cfg_.boot));
    // Its own stream, so turning the transient on changes nothing else of the boot.
    Rng transient_rng(mix_seed(device_seed, 0x4000000 + cfg_.boot));
    for (int i = 0; i < 3; ++i) {
        const double sign = transient_rng.uniform() < 0.5 ? -1.0 : 1.0;
        transient_rad_s_[i] = sign * e.transient_rad_s * std::max(0.0, 1.0 + 0.2 * transient_rng.normal());
    }
    transient_tau_s_ = e.transient_tau_s * std::exp(0.2 * transient_rng.normal());
    if (e.transient_shape != TransientShape::Exponential) {  // draws only here: exponential boots stay as they were
        transient_onset_s_ = e.transient_onset_s * std::exp(0.2 * transient_rng.normal());
        transient_duration_s_ = e.transient_duration_s * std::exp(0.2 * transient_rng.normal());
    }

    Mat3 ma;
    const Vec3& m = e.misalignment_rad;
    ma << 0, -m.z(), m.y(), m.z(), 0, -m.x(), -m.y(), m.x(), 0;
    M_ = Mat3::Identity() + Mat3(e.scale_factor.asDiagonal()) + ma;

    // Flicker as log-spaced Gauss-Markov terms of equal variance s^2. Their summed
    // one-sided PSD is s^2/(f ln r); Allan flicker floor 0.664*B needs h_-1 = B^2/pi,
    // so s^2 = B^2 ln(r)/pi.
    const int n = e.flicker_terms;
    const double ln_r = std::log(e.flicker_tau_max_s / e.flicker_tau_min_s) / (n - 1);
    const double var_term = e.bias_instability_rad_s * e.bias_instability_rad_s * ln_r / kPi;
    Rng init_rng(mix_seed(device_seed, 0x3000000 + cfg_.boot));
    for (int i = 0; i < n; ++i) {
        const double tau = e.flicker_tau_min_s * std::exp(ln_r * i);
        const double phi = std::exp(-dt_s_ / tau);
        gm_phi_.push_back(phi);
        gm_sigma_.push_back(std::sqrt(var_term * (1 - phi * phi)));
        // Start in the stationary distribution so the first seconds are not special.
        const double s0 = std::sqrt(var_term);
        gm_state_.push_back(Vec3(init_rng.normal(0, s0), init_rng.normal(0, s0), init_rng.normal(0, s0)));
    }
    R_world_body_ =
        (Eigen::AngleAxisd(tilt_.x(), Vec3::UnitX()) * Eigen::AngleAxisd(tilt_.y(), Vec3::UnitY())).toRotationMatrix();
    double t = 0;
    for (const auto& s : cfg_.scenario.segments) {
        seg_start_s_.push_back(t);
        t += s.duration_s;
    }
}

Vec3 GyroSimulator::motion_rate(double t_s, bool& moving) const {
    moving = false;
    const auto& segs = cfg_.scenario.segments;
    for (size_t i = 0; i < segs.size(); ++i) {
        const double local = t_s - seg_start_s_[i];
        if (local < 0 || local >= segs[i].duration_s) continue;
        const Segment& s = segs[i];
        switch (s.kind) {
            case SegmentKind::Still: return Vec3::Zero();
            case SegmentKind::Rotate:
            case SegmentKind::SlowRotate: moving = true; return s.rate_rad_s * s.axis;
            case SegmentKind::Tap: moving = true; return s.rate_rad_s * std::sin(kPi * local / s.duration_s) * s.axis;
            case SegmentKind::Vibration:
                moving = true;
                return s.rate_rad_s * std::sin(2 * kPi * s.freq_hz * local) * s.axis;
        }
    }
    return Vec3::Zero();
}

void GyroSimulator::next(ImuSample& out, SimTruth& truth) {
    const GyroErrorModel& e = cfg_.error;
    const double t_s = double(k_) * dt_s_;

    // Bias: turn-on + flicker + rate random walk + temperature.
    Vec3 flicker = Vec3::Zero();
    for (size_t i = 0; i < gm_state_.size(); ++i) {
        Vec3& x = gm_state_[i];
        for (int a = 0; a < 3; ++a) x[a] = gm_phi_[i] * x[a] + gm_sigma_[i] * noise_rng_.normal();
        flicker += x;
    }
    const double rrw_step = e.rrw_rad_s_sqrt_s * std::sqrt(dt_s_);
    for (int a = 0; a < 3; ++a) rrw_state_[a] += rrw_step * noise_rng_.normal();
    const double temp_c = cfg_.temp_start_c + cfg_.temp_warmup_c * (1.0 - std::exp(-t_s / cfg_.temp_warmup_tau_s));
    Vec3 bias =
        turn_on_bias_ + flicker + rrw_state_ + Vec3::Constant(e.temp_slope_rad_s_per_c * (temp_c - cfg_.temp_start_c));
    truth.transient_rad_s.setZero();
    if (e.transient_rad_s > 0) truth.transient_rad_s = transient_rad_s_ * transient_factor(t_s);
    bias += truth.transient_rad_s;

    bool moving = false;
    const Vec3 rate = motion_rate(t_s, moving);
    const double white_sigma = e.arw_rad_s_sqrt_hz * std::sqrt(cfg_.rate_hz);
    Vec3 measured = M_ * rate + bias;
    for (int a = 0; a < 3; ++a) measured[a] += white_sigma * noise_rng_.normal();

    if (e.quantization_rad > 0) {
        // Quantize the integrated angle, as a rate-integrating sensor's counter does.
        angle_true_ += measured * dt_s_;
        // IEEE-952's Q is step/sqrt(12): Allan deviation sqrt(3) Q / tau.
        const double step = e.quantization_rad * std::sqrt(12.0);
        Vec3 q;
        for (int a = 0; a < 3; ++a) q[a] = std::round(angle_true_[a] / step) * step;
        measured = (q - angle_quant_prev_) / dt_s_;
        angle_quant_prev_ = q;
    }

    out.t_ns = t0_ns_ + int64_t(std::llround(t_s * 1e9));
    out.gyro_rad_s = measured;
    out.has_accel = cfg_.with_accel;
    if (cfg_.with_accel) {
        const Vec3 g_world(0, 0, kStandardGravity_m_s2);
        const double accel_sigma = e.accel_noise_m_s2_sqrt_hz * std::sqrt(cfg_.rate_hz);
        out.accel_m_s2 = R_world_body_.transpose() * g_world;
        for (int a = 0; a < 3; ++a) out.accel_m_s2[a] += accel_sigma * noise_rng_.normal();
    }
    out.has_temp = cfg_.with_temp;
    out.temp_c = temp_c;
    if (rate.squaredNorm() > 0) {
        const double angle = rate.norm() * dt_s_;
        R_world_body_ = R_world_body_ * Eigen::AngleAxisd(angle, rate.normalized()).toRotationMatrix();
    }
    truth.rate_rad_s = rate;
    truth.bias_rad_s = bias;
    truth.moving = moving;
    ++k_;
}

}  // namespace gyrod
