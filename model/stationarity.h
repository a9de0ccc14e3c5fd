// Stationarity detector in the GLRT ("SHOE") family, fed sample by sample.
//  - gyro energy about the window mean, normalised by the white-noise variance,
//    tested against a chi-square quantile for a false-alarm probability;
//  - drift of block means against the start of the still stretch, for gyro and
//    for the gravity direction (Android's gyro-cal spread check), which catches
//    slow drifts and slow rotations that pass a variance test;
//  - an optional external hint (GPIO parking brake, ...) that forces the decision;
//  - hysteresis: still only after min_still_s of consecutive still windows.
// Limitation: a perfectly constant rotation about the gravity axis, or below
// the accel drift floor, is indistinguishable from bias (see docs/architecture.md, "The model").
#pragma once
#include <vector>

#include "model/types.h"

namespace gyrod {

struct StationarityOptions {
    double window_s = 0.25;          // sliding window and drift block length (s)
    double false_alarm_prob = 1e-4;  // P(moving | still) per window test (-)
    double drift_z = 5.0;            // block-mean drift threshold in standard errors (-)
    double min_still_s = 0.1;        // still must hold this long before it is reported (s)
    double gyro_noise_rad_s = 0.0;   // per-sample white noise sigma (rad/s); 0 = learn online
    // gyro_noise_rad_s is an earlier boot's learned one, not a datasheet's or
    // the source's: the still tests take it on the high side, as they take a
    // noise learned from a full envelope, since a device's noise moves a
    // little from boot to boot.
    bool gyro_noise_remembered = false;
    double accel_noise_m_s2 = 0.0;        // per-sample accel noise sigma (m/s^2); 0 = learn online
    double max_gyro_noise_rad_s = 0.05;   // cap on the learned gyro noise (rad/s)
    double max_accel_noise_m_s2 = 0.3;    // cap on the learned accel noise (m/s^2)
    int envelope_blocks = 64;             // history of block variances for the lower envelope (-)
    double max_temp_rate_c_per_s = 0.05;  // faster temperature change between blocks is not still (degC/s)
};

struct StillDecision {
    bool ready = false;          // the window is full, so the test means something
    bool still = false;          // after hysteresis
    bool raw_still = false;      // this window's test alone (after hint and veto)
    bool own_still = false;      // this window's test on this device's data (after the hint, before a veto)
    bool strong_motion = false;  // this window's energy twice the threshold: clear motion, not a false alarm
    double confidence = 0;       // 0..1, margin of the statistic below its threshold
};

class StationarityDetector {
public:
    StationarityDetector(const StationarityOptions& options, double rate_hz);

    StillDecision update(const ImuSample& s);
    // External hint: +1 forces still, -1 forces moving, 0 = none.
    void set_hint(int hint) { hint_ = hint; }
    // A motion veto from outside (an array whose other members see motion): the
    // window counts as moving whatever this device's data say. It can only
    // withhold stillness, never grant it.
    void set_veto(bool veto) { veto_ = veto; }
    void reset();

    double gyro_noise_rad_s() const;  // per-sample white noise sigma: told, or learned (unbiased)
    // The per-sample sigma the still tests use: told, or learned on the high side.
    double threshold_gyro_noise_rad_s() const;
    double gyro_noise_density_rad_s_sqrt_hz() const { return gyro_noise_rad_s() / std::sqrt(rate_hz_); }
    int window_samples() const { return w_; }
    // When still turns true, how many samples before that one lay in the
    // windows that passed: they were judged still too.
    int still_onset_lookback() const { return w_ + min_still_samples_ - 2; }
    // Whether an external hint decides (its windows prove nothing about the samples).
    bool hinted() const { return hint_ != 0; }

private:
    void end_block();
    void push_accel(const Vec3& a);
    void drop_accel();

    StationarityOptions opt_;
    double rate_hz_;
    int w_;  // samples per window
    std::vector<Vec3> ring_g_, ring_a_;
    int head_ = 0, filled_ = 0;
    Vec3 ref_g_ = Vec3::Zero();  // offset to keep running sums well conditioned
    Vec3 sum_g_ = Vec3::Zero(), sumsq_g_ = Vec3::Zero();
    Vec3 sum_a_ = Vec3::Zero(), sumsq_a_ = Vec3::Zero();
    bool ref_set_ = false;
    double chi_threshold_ = 0;  // on sum of normalised variances * (W-1)
    // The thresholds in use: chi_threshold_ for a noise configured, the F
    // quantile for the blocks a learned one came from.
    double gyro_threshold_ = 0, accel_threshold_ = 0;
    double learned_threshold(int blocks) const;
    // The two corrections of the least of `blocks` block variances (-).
    double envelope_correction(int blocks) const;
    double envelope_high_correction(int blocks) const;
    // Blocks.
    int in_block_ = 0;
    Vec3 blk_g_ = Vec3::Zero(), blk_a_ = Vec3::Zero();
    Vec3 blk_sumsq_g_ = Vec3::Zero(), blk_sumsq_a_ = Vec3::Zero();
    std::vector<double> env_g_, env_a_;  // block variances (mean over axes)
    int env_head_ = 0, env_count_ = 0;
    double learned_g_var_ = 0, learned_a_var_ = 0;
    double threshold_g_var_ = 0;       // the least block variance corrected on the high side, for the tests
    double remembered_high_side_ = 1;  // that side's ratio to the noise at a full envelope (-)
    bool anchor_set_ = false;
    Vec3 anchor_g_ = Vec3::Zero(), anchor_a_dir_ = Vec3::Zero();
    bool drift_ = false;
    bool block_energy_ok_ = true, prev_block_ok_ = false;  // every sample of the block passed the energy test
    Vec3 prev_g_ = Vec3::Zero(), prev_a_dir_ = Vec3::Zero();
    double blk_temp_ = 0, prev_temp_ = 0;
    bool has_temp_ = false, prev_temp_valid_ = false;
    int head_a_ = 0, filled_a_ = 0;  // the accel window: distinct readings
    int64_t last_accel_t_ns_ = INT64_MIN;
    int since_accel_ = 0;  // samples since the last new accel reading
    int blk_accel_n_ = 0;  // accel readings in this block
    int still_run_ = 0;
    int min_still_samples_;
    int hint_ = 0;
    bool veto_ = false;
};

// Standard normal quantile (Acklam), for thresholds from probabilities.
double normal_quantile(double p);
// Upper chi-square quantile for df degrees of freedom (Wilson-Hilferty).
double chi_square_quantile(double p, double df);
// Upper F quantile for (df1, df2) degrees of freedom (Paulson).
double f_quantile(double p, double df1, double df2);

}  // namespace gyrod
