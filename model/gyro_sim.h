// Simulated gyro following eq. (1)-(2) of the seed paper,
//   w~ = M w + b + w_g,   M = I + M_SF + M_MA,
// with the IEEE-952 noise terms: angle random walk N, bias instability B
// (flicker, as a sum of Gauss-Markov processes), rate random walk K and angle
// quantization Q. It always knows the true bias, so estimates can be scored.
#pragma once
#include <string>
#include <string_view>
#include <vector>

#include "model/base/result.h"
#include "model/base/rng.h"
#include "model/types.h"

namespace gyrod {

// Shapes of the power-on settling offset, amplitude a:
//   exponential  a * exp(-t / tau) from power-up;
//   bump         0 until onset, then a raised-cosine bump of the duration's width;
//   step         0 until onset, a for the duration, then a * exp(-t' / tau).
enum class TransientShape { Exponential, Bump, Step };
Result<TransientShape> parse_transient_shape(std::string_view name);
// The shape's factor on the amplitude at t_s after power-up (-).
double transient_shape_factor(TransientShape shape, double onset_s, double duration_s, double tau_s, double t_s);

// Error model of one device. Units are in each comment.
struct GyroErrorModel {
    double arw_rad_s_sqrt_hz = 1.0e-3;       // N: white rate noise density (rad/s/sqrt(Hz)); Allan sigma(1 s) = N
    double bias_instability_rad_s = 1.0e-4;  // B: Allan flicker floor is 0.664*B (rad/s)
    double rrw_rad_s_sqrt_s = 1.0e-6;        // K: rate random walk (rad/s/sqrt(s)); Allan K*sqrt(tau/3)
    double quantization_rad = 0.0;           // Q: IEEE-952 quantization coefficient (rad), step = Q*sqrt(12); 0 = off
    Vec3 scale_factor = Vec3::Zero();        // diagonal of M_SF (unitless; 1e-3 = 1000 ppm)
    Vec3 misalignment_rad = Vec3::Zero();    // (x,y,z) of the skew-symmetric M_MA (rad)
    double device_bias_spread_rad_s = 0.02;  // spread of the per-device mean turn-on bias, per axis (rad/s)
    double turn_on_repeatability_rad_s = 5e-3;  // per-boot spread around the device mean, per axis (rad/s)
    double temp_slope_rad_s_per_c = 0.0;        // bias temperature coefficient, per axis (rad/s/degC)
    double accel_noise_m_s2_sqrt_hz = 2.0e-3;   // accel white noise density (m/s^2/sqrt(Hz))
    double flicker_tau_min_s = 0.3;             // shortest Gauss-Markov correlation time of the flicker (s)
    double flicker_tau_max_s = 3000.0;          // longest Gauss-Markov correlation time of the flicker (s)
    int flicker_terms = 12;                     // Gauss-Markov processes per axis for the flicker
    // Power-on settling: an offset of a per-axis amplitude on the bias, in one of
    // three shapes (TransientShape). Per boot, each axis draws a sign and
    // |amplitude| about this device value (20 % spread), and tau, onset and
    // duration draw about their device values (20 % log-normal spread).
    double transient_rad_s = 0.0;  // device's typical |amplitude| per axis (rad/s); 0 = off
    double transient_tau_s = 0.3;  // device's typical settling time constant (s)
    TransientShape transient_shape = TransientShape::Exponential;
    double transient_onset_s = 0.0;     // bump and step: when the offset starts, after power-up (s)
    double transient_duration_s = 0.5;  // bump: its width; step: how long it holds (s)
};

enum class SegmentKind { Still, Rotate, Tap, Vibration, SlowRotate };

// One piece of a motion script. After the last segment the platform stays still.
struct Segment {
    SegmentKind kind = SegmentKind::Still;
    double duration_s = 1.0;    // (s)
    double rate_rad_s = 0.0;    // rotate/slow: constant rate; tap: peak rate; vibration: amplitude (rad/s)
    Vec3 axis = Vec3::UnitZ();  // unit rotation axis, body frame
    double freq_hz = 0.0;       // vibration frequency (Hz)
};

struct Scenario {
    std::vector<Segment> segments;
    double total_s() const;
};

// Parses a preset name (boot-still, boot-moving, taps, vibration, mixed, slow)
// or a script "still:3+rotate:2:0.5:z+tap:0.05:3:x+vib:2:0.2:15:y+slow:5:0.002:z".
Result<Scenario> parse_scenario(std::string_view text);

struct SimConfig {
    std::string device = "sim0";  // device name; with seed, names one physical device
    uint64_t seed = 1;            // device seed: same device + seed = same device across boots
    uint32_t boot = 0;            // power cycle index: draws a new turn-on bias
    double rate_hz = 200.0;       // output data rate (Hz), 10..8000
    GyroErrorModel error;
    Scenario scenario;  // empty = still forever
    bool with_accel = true;
    bool with_temp = true;
    double temp_start_c = 25.0;        // temperature at power-up (degC)
    double temp_warmup_c = 0.0;        // self-heating rise towards which temperature settles (degC)
    double temp_warmup_tau_s = 120.0;  // self-heating time constant (s)
    double max_tilt_rad = 0.2;         // random static tilt of the platform, per axis (rad)
};

Status validate(const SimConfig& config);

// What the simulator knows and the estimator must guess.
struct SimTruth {
    Vec3 rate_rad_s = Vec3::Zero();       // true body rate
    Vec3 bias_rad_s = Vec3::Zero();       // true total bias at this sample (turn-on + flicker + rrw + temp + transient)
    Vec3 transient_rad_s = Vec3::Zero();  // the power-on transient's part of it, which settles away
    bool moving = false;                  // platform in motion (per the script)
};

class GyroSimulator {
public:
    explicit GyroSimulator(const SimConfig& config);

    // Produces the next sample (t_ns counts from t0_ns at 1/rate steps). Never allocates.
    void next(ImuSample& out, SimTruth& truth);

    void set_t0_ns(int64_t t0_ns) { t0_ns_ = t0_ns; }
    const SimConfig& config() const { return cfg_; }
    Vec3 turn_on_bias() const { return turn_on_bias_; }
    // This boot's power-on transient: amplitude at t = 0 per axis (rad/s), time constant (s).
    Vec3 transient_rad_s() const { return transient_rad_s_; }
    double transient_tau_s() const { return transient_tau_s_; }
    double transient_onset_s() const { return transient_onset_s_; }
    double transient_duration_s() const { return transient_duration_s_; }
    Vec3 device_mean_bias() const { return device_mean_bias_; }
    Mat3 gain_matrix() const { return M_; }
    uint64_t index() const { return k_; }

private:
    Vec3 motion_rate(double t_s, bool& moving) const;

    SimConfig cfg_;
    Mat3 M_;
    Vec3 device_mean_bias_, turn_on_bias_;
    Vec3 transient_rad_s_ = Vec3::Zero();
    double transient_tau_s_ = 0.3;
    double transient_onset_s_ = 0.0, transient_duration_s_ = 0.5;
    // The shape's factor at t_s after power-up (times the amplitude: the offset).
    double transient_factor(double t_s) const;
    Rng noise_rng_;
    double dt_s_;
    int64_t t0_ns_ = 0;
    uint64_t k_ = 0;
    std::vector<double> gm_phi_, gm_sigma_;  // per term: exp(-dt/tau), driving-noise sigma
    std::vector<Vec3> gm_state_;             // per term, per axis
    Vec3 rrw_state_ = Vec3::Zero();
    Vec3 angle_true_ = Vec3::Zero(), angle_quant_prev_ = Vec3::Zero();
    Mat3 R_world_body_;  // attitude, for gravity in the body frame
    Vec3 tilt_;
    std::vector<double> seg_start_s_;
};

}  // namespace gyrod
