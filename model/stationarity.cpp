#include "model/stationarity.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace gyrod {

double normal_quantile(double p) {
    static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                               1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
    static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                               6.680131188771972e+01, -1.328068155288572e+01};
    static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                               -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
    static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                               3.754408661907416e+00};
    p = std::clamp(p, 1e-300, 1.0 - 1e-16);
    if (p < 0.02425) {
        const double q = std::sqrt(-2 * std::log(p));
        return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
               ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
    }
    if (p > 1 - 0.02425) return -normal_quantile(1 - p);
    const double q = p - 0.5, r = q * q;
    return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
           (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

double chi_square_quantile(double p_upper, double df) {
    const double z = normal_quantile(1.0 - p_upper);
    const double h = 2.0 / (9.0 * df);
    const double t = 1.0 - h + z * std::sqrt(h);
    return df * t * t * t;
}

// Paulson's cube-root normal approximation to F, solved for F.
double f_quantile(double p_upper, double df1, double df2) {
    const double z = normal_quantile(1.0 - p_upper);
    const double a = 2.0 / (9.0 * df1), b = 2.0 / (9.0 * df2);
    const double qa = (1 - b) * (1 - b) - z * z * b, qb = (1 - a) * (1 - b), qc = (1 - a) * (1 - a) - z * z * a;
    if (!(qa > 0)) return std::numeric_limits<double>::infinity();  // df2 too small for the approximation
    const double x = (qb + std::sqrt(std::max(0.0, qb * qb - qa * qc))) / qa;
    return x * x * x;
}

StationarityDetector::StationarityDetector(const StationarityOptions& options, double rate_hz)
    : opt_(options), rate_hz_(rate_hz) {
    w_ = std::max(8, int(std::lround(opt_.window_s * rate_hz)));
    ring_g_.assign(size_t(w_), Vec3::Zero());
    ring_a_.assign(size_t(w_), Vec3::Zero());
    env_g_.assign(size_t(std::max(1, opt_.envelope_blocks)), 0.0);
    env_a_.assign(env_g_.size(), 0.0);
    chi_threshold_ = chi_square_quantile(opt_.false_alarm_prob, 3.0 * (w_ - 1));
    gyro_threshold_ = accel_threshold_ = chi_threshold_;
    min_still_samples_ = std::max(1, int(std::lround(opt_.min_still_s * rate_hz)));
    const int full = int(env_g_.size());
    remembered_high_side_ = std::sqrt(envelope_high_correction(full) / envelope_correction(full));
    reset();
}

// A noise learned from a few blocks is nearly as noisy as the window tested
// against it: the ratio of the two is F-distributed, not chi-square (the
// blocks' degrees of freedom as the second; the envelope's correction keeps
// the estimate from reading low, not from being noisy).
double StationarityDetector::learned_threshold(int blocks) const {
    const double df = 3.0 * (w_ - 1);
    if (blocks <= 0) return chi_threshold_;  // the cap is in use, far above any still noise
    return std::max(chi_threshold_, df * f_quantile(opt_.false_alarm_prob, df, df * blocks));
}

double StationarityDetector::envelope_correction(int blocks) const {
    const double df = 3.0 * (w_ - 1);
    const double p_min = 0.625 / (double(std::max(blocks, 1)) + 0.25);
    return df / chi_square_quantile(1.0 - p_min, df);
}

double StationarityDetector::envelope_high_correction(int blocks) const {
    const double z_min = blocks > 1 ? std::sqrt(2.0 * std::log(double(blocks))) : 0.0;
    return 1.0 / std::max(0.3, 1.0 - z_min * std::sqrt(2.0 / (3.0 * (w_ - 1))));
}

void StationarityDetector::reset() {
    head_ = filled_ = in_block_ = 0;
    sum_g_ = sumsq_g_ = sum_a_ = sumsq_a_ = Vec3::Zero();
    blk_g_ = blk_a_ = blk_sumsq_g_ = blk_sumsq_a_ = Vec3::Zero();
    ref_set_ = anchor_set_ = drift_ = false;
    prev_block_ok_ = prev_temp_valid_ = false;
    blk_temp_ = 0;
    blk_accel_n_ = 0;
    head_a_ = filled_a_ = 0;
    since_accel_ = 0;
    last_accel_t_ns_ = INT64_MIN;
    still_run_ = 0;
}

double StationarityDetector::gyro_noise_rad_s() const {
    if (opt_.gyro_noise_rad_s > 0) return opt_.gyro_noise_rad_s;
    if (learned_g_var_ > 0) return std::min(std::sqrt(learned_g_var_), opt_.max_gyro_noise_rad_s);
    return opt_.max_gyro_noise_rad_s;
}

double StationarityDetector::threshold_gyro_noise_rad_s() const {
    if (opt_.gyro_noise_rad_s > 0)
        return opt_.gyro_noise_rad_s * (opt_.gyro_noise_remembered ? remembered_high_side_ : 1.0);
    if (threshold_g_var_ > 0) return std::min(std::sqrt(threshold_g_var_), opt_.max_gyro_noise_rad_s);
    return opt_.max_gyro_noise_rad_s;
}

// Accel is a stream of its own: a reading counts once, however many gyro
// samples carry it (a separate accel device read late holds its latest
// reading across several), so repeats never shrink the noise it shows.
void StationarityDetector::push_accel(const Vec3& a) {
    if (filled_a_ == w_) {
        const Vec3& old = ring_a_[size_t(head_a_)];
        sum_a_ -= old;
        sumsq_a_ -= old.cwiseProduct(old);
    } else {
        ++filled_a_;
    }
    ring_a_[size_t(head_a_)] = a;
    head_a_ = (head_a_ + 1) % w_;
    sum_a_ += a;
    sumsq_a_ += a.cwiseProduct(a);
    blk_a_ += a;
    blk_sumsq_a_ += a.cwiseProduct(a);
    ++blk_accel_n_;
}

// No reading for a whole window: the accel window starts again when one comes.
void StationarityDetector::drop_accel() {
    head_a_ = filled_a_ = 0;
    sum_a_ = sumsq_a_ = Vec3::Zero();
    anchor_a_dir_ = prev_a_dir_ = Vec3::Zero();
}

void StationarityDetector::end_block() {
    const double n = w_;
    const Vec3 mean_g = blk_g_ / n;
    const double var_g = ((blk_sumsq_g_ / n - mean_g.cwiseProduct(mean_g)) * n / (n - 1)).mean();
    // Only blocks with (nearly) a reading per sample tell the accel noise;
    // sparse ones would drag the lower envelope down and make the accel test
    // refuse every still window later.
    const double na = std::max(blk_accel_n_, 2);
    const Vec3 mean_a = blk_a_ / na;
    const double var_a = ((blk_sumsq_a_ / na - mean_a.cwiseProduct(mean_a)) * na / (na - 1)).mean();
    const bool accel_block = blk_accel_n_ >= std::max(8, int(0.9 * w_));
    blk_accel_n_ = 0;
    env_g_[size_t(env_head_)] = std::max(var_g, 0.0);
    env_a_[size_t(env_head_)] = accel_block ? std::max(var_a, 0.0) : std::numeric_limits<double>::infinity();
    env_head_ = (env_head_ + 1) % int(env_g_.size());
    env_count_ = std::min(env_count_ + 1, int(env_g_.size()));
    // Lower envelope of block variances: the least of env_count_ noisy
    // estimates, which reads low. For the noise learned, corrected by where
    // the least of M chi-squares falls (Blom's position for it, p = 0.625 /
    // (M + 0.25)); for the thresholds, by a normal's expected least taken as
    // -sqrt(2 ln M), which overcorrects by 6 to 11 % and so keeps passing
    // still windows whose blocks hold more than white noise.
    double min_g = env_g_[0], min_a = env_a_[0];
    int accel_blocks = 0;
    for (int i = 0; i < env_count_; ++i) {
        min_g = std::min(min_g, env_g_[size_t(i)]);
        min_a = std::min(min_a, env_a_[size_t(i)]);
        accel_blocks += std::isfinite(env_a_[size_t(i)]) ? 1 : 0;
    }
    if (opt_.gyro_noise_rad_s <= 0) gyro_threshold_ = learned_threshold(env_count_);
    if (opt_.accel_noise_m_s2 <= 0) accel_threshold_ = learned_threshold(accel_blocks);
    const double corr = envelope_high_correction(env_count_);
    const double max_g_var = opt_.max_gyro_noise_rad_s * opt_.max_gyro_noise_rad_s;
    threshold_g_var_ = std::min(min_g * corr, max_g_var);
    learned_g_var_ = std::min(min_g * envelope_correction(env_count_), max_g_var);
    learned_a_var_ = std::min(min_a * corr, opt_.max_accel_noise_m_s2 * opt_.max_accel_noise_m_s2);

    // Drift of this block's mean against the start of the still stretch.
    const double sg = threshold_gyro_noise_rad_s() * std::sqrt(2.0 / n);
    const double sa = (opt_.accel_noise_m_s2 > 0 ? opt_.accel_noise_m_s2 : std::sqrt(std::max(learned_a_var_, 1e-12))) *
                      std::sqrt(2.0 / n);
    const bool accel_ok = accel_block && mean_a.norm() > 1.0;
    const Vec3 a_dir = accel_ok ? Vec3(mean_a.normalized()) : Vec3::Zero();
    auto drifted = [&](const Vec3& ref_g, const Vec3& ref_a_dir) {
        if (((mean_g - ref_g).cwiseAbs().array() > opt_.drift_z * sg).any()) return true;
        if (!accel_ok || ref_a_dir.isZero()) return false;
        const double angle = std::acos(std::clamp(a_dir.dot(ref_a_dir), -1.0, 1.0));
        return angle > opt_.drift_z * sa / mean_a.norm();
    };
    // Against the start of the still stretch (slow drifts), and against the
    // previous block when both passed the energy test (slow rotations whose
    // energy hovers at the threshold and keeps resetting the stretch).
    drift_ = (anchor_set_ && drifted(anchor_g_, anchor_a_dir_)) ||
             (prev_block_ok_ && block_energy_ok_ && drifted(prev_g_, prev_a_dir_));
    // Temperature stability: a sensor warming fast is drifting, whatever the gyro says.
    if (has_temp_) {
        const double temp = blk_temp_ / n;
        if (prev_temp_valid_ && std::abs(temp - prev_temp_) > opt_.max_temp_rate_c_per_s * (n / rate_hz_))
            drift_ = true;
        prev_temp_ = temp;
        prev_temp_valid_ = true;
    }
    blk_temp_ = 0;
    prev_block_ok_ = block_energy_ok_;
    prev_g_ = mean_g;
    prev_a_dir_ = a_dir;
    block_energy_ok_ = true;
    if (!anchor_set_ || drift_) {
        anchor_g_ = mean_g;
        anchor_a_dir_ = accel_ok ? a_dir : Vec3::Zero();
        anchor_set_ = true;
    }
    blk_g_ = blk_a_ = blk_sumsq_g_ = blk_sumsq_a_ = Vec3::Zero();
    in_block_ = 0;
}

StillDecision StationarityDetector::update(const ImuSample& s) {
    if (!ref_set_) {
        ref_g_ = s.gyro_rad_s;
        ref_set_ = true;
    }
    const Vec3 g = s.gyro_rad_s - ref_g_;
    // A reading of its own, or the one the last sample carried (accel_t_ns tells; 0 = this scan's).
    if (s.has_accel && (s.accel_t_ns == 0 || s.accel_t_ns != last_accel_t_ns_)) {
        last_accel_t_ns_ = s.accel_t_ns;
        since_accel_ = 0;
        push_accel(s.accel_m_s2);
    } else if (++since_accel_ == w_) {
        drop_accel();
    }
    if (filled_ == w_) {
        const Vec3& og = ring_g_[size_t(head_)];
        sum_g_ -= og;
        sumsq_g_ -= og.cwiseProduct(og);
    } else {
        ++filled_;
    }
    ring_g_[size_t(head_)] = g;
    head_ = (head_ + 1) % w_;
    sum_g_ += g;
    sumsq_g_ += g.cwiseProduct(g);

    blk_g_ += g;
    blk_sumsq_g_ += g.cwiseProduct(g);
    has_temp_ = s.has_temp;
    blk_temp_ += s.has_temp ? s.temp_c : 0.0;
    if (++in_block_ == w_) end_block();

    StillDecision d;
    d.ready = filled_ == w_;
    bool energy_ok = false, strong_motion = false;
    if (filled_ < w_) {
        d.raw_still = false;
    } else {
        const double n = w_;
        const Vec3 mean = sum_g_ / n;
        const Vec3 var = (sumsq_g_ / n - mean.cwiseProduct(mean)) * n;  // sum of squares about mean
        const double sigma2 = std::pow(threshold_gyro_noise_rad_s(), 2);
        // Each statistic ~ chi2(3(W-1)) when still, over its threshold.
        double stat = var.sum() / sigma2 / gyro_threshold_;
        if (filled_a_ == w_ && since_accel_ < w_ / 4 + 2) {  // a full window of readings, and a recent one
            const Vec3 am = sum_a_ / n;
            const Vec3 av = (sumsq_a_ / n - am.cwiseProduct(am)) * n;
            const double sa2 = opt_.accel_noise_m_s2 > 0 ? opt_.accel_noise_m_s2 * opt_.accel_noise_m_s2
                                                         : std::max(learned_a_var_, 1e-8);
            // Accel energy joins as a second, equally weighted test.
            stat = std::max(stat, av.sum() / sa2 / accel_threshold_);
        }
        energy_ok = stat < 1.0;
        strong_motion = stat > 2.0;
        d.raw_still = energy_ok && !drift_;
        d.confidence = std::clamp(1.0 - stat, 0.0, 1.0) * (drift_ ? 0.0 : 1.0);
    }
    if (hint_ > 0) {
        d.raw_still = true;
        d.confidence = 1.0;
    }
    if (hint_ < 0) {
        d.raw_still = false;
        d.confidence = 0.0;
    }
    d.own_still = d.raw_still;
    if (veto_ && hint_ <= 0) {
        d.raw_still = false;
        d.confidence = 0.0;
    }
    still_run_ = d.raw_still ? still_run_ + 1 : 0;
    // Only clear motion (twice the threshold) starts a new stretch; energy
    // hovering at the threshold (slow rotation) keeps the drift references.
    if (strong_motion && hint_ <= 0) anchor_set_ = false;
    if (strong_motion) block_energy_ok_ = false;
    d.strong_motion = strong_motion;
    d.still = still_run_ >= min_still_samples_;
    return d;
}

}  // namespace gyrod
