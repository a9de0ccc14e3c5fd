#include "model/calibrator.h"
#include "model/estimators.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace gyrod {

std::string_view to_string(CalState s) {
    switch (s) {
        case CalState::Prior: return "prior";
        case CalState::WaitingStill: return "waiting-still";
        case CalState::Calibrating: return "calibrating";
        case CalState::Calibrated: return "calibrated";
        case CalState::Moving: return "moving";
        case CalState::Tracking: return "tracking";
    }
    return "?";
}

std::string_view to_string(BiasMethod m) {
    switch (m) {
        case BiasMethod::None: return "none";
        case BiasMethod::Prior: return "prior";
        case BiasMethod::Mean: return "mean";
        case BiasMethod::Kalman: return "kalman";
        case BiasMethod::Cnn: return "cnn";
        case BiasMethod::Fused: return "fused";
    }
    return "?";
}

double CalibratorOptions::process_noise_rad_s_sqrt_s() const { return process_noise_rad_s_sqrt_s(rrw_rad_s_sqrt_s); }

double CalibratorOptions::process_noise_rad_s_sqrt_s(double rrw) const {
    const double flicker = 0.664 * bias_instability_rad_s;
    return std::sqrt(bias_random_walk_rad_s_sqrt_s * bias_random_walk_rad_s_sqrt_s + rrw * rrw +
                     2.0 * flicker * flicker / 100.0);
}

void Calibrator::set_process_noise() {
    for (int a = 0; a < 3; ++a) q2_[a] = std::pow(opt_.process_noise_rad_s_sqrt_s(rrw_axes_[a]), 2);
}

Calibrator::Calibrator(const CalibratorOptions& options, double rate_hz, const BiasPrior& prior, CnnModel* cnn)
    : opt_(options),
      rate_hz_(rate_hz),
      rrw_axes_(Vec3::Constant(options.rrw_rad_s_sqrt_s)),
      allan_(rate_hz, prior.allan),
      b_told_(options.bias_instability_rad_s > 0),
      k_told_(options.rrw_rad_s_sqrt_s > 0),
      detector_(options.stationarity, rate_hz),
      prior_(prior),
      cnn_(cnn) {
    set_process_noise();
    block_n_ = std::max(4, int(std::lround(opt_.block_s * rate_hz)));
    recent_g_.assign(size_t(std::max(0, detector_.still_onset_lookback())), Vec3::Zero());
    recent_t_.assign(recent_g_.size(), 0);
    if (cnn_) {
        first_window_.assign(size_t(std::ceil(opt_.calib_window_s * rate_hz)) + size_t(block_n_), Vec3::Zero());
        for (auto& b : block_raw_) b.assign(size_t(block_n_), Vec3::Zero());
    }
    est_.calib_window_s = opt_.calib_window_s;
    if (prior_.valid && prior_.bias_rad_s.allFinite() && prior_.sigma_rad_s.allFinite() &&
        prior_.sigma_rad_s.minCoeff() >= 0 && prior_.bias_rad_s.cwiseAbs().maxCoeff() <= opt_.max_abs_bias_rad_s) {
        bias_ = prior_.bias_rad_s;
        P_ = prior_.sigma_rad_s.cwiseProduct(prior_.sigma_rad_s);
        for (int a = 0; a < 3; ++a) {
            const double q = prior_.tail_probability[a], core = prior_.core_sigma_rad_s[a],
                         tail = prior_.tail_sigma_rad_s[a];
            if (!(q > 0 && q < 1 && core > 0 && std::isfinite(tail) && tail >= core)) continue;
            P_[a] = core * core;
            tail_probability_[a] = q;
            tail_excess_var_[a] = tail * tail - core * core;
            single_normal_excess_var_[a] = std::max(0.0, prior_.sigma_rad_s[a] * prior_.sigma_rad_s[a] - core * core);
        }
        est_.method = BiasMethod::Prior;
    } else {
        prior_.valid = false;
        bias_.setZero();
        P_ = Vec3::Constant(opt_.unknown_bias_sigma_rad_s * opt_.unknown_bias_sigma_rad_s);
    }
    // Only a prior taken in teaches it: a rejected one's boots are not this device's as it is now.
    early_offset_probability_ =
        prior_.valid ? learned_early_offset_probability(opt_.early_offset_probability, opt_.early_offset_assumed_boots,
                                                        prior_.early_offset_log_bfs)
                     : std::max(0.0, opt_.early_offset_probability);
    in_progress_probability_ =
        prior_.valid ? learned_early_offset_probability(opt_.offset_in_progress_probability,
                                                        opt_.early_offset_assumed_boots, prior_.early_offset_log_bfs)
                     : 0.0;
    // The earlier boots' settling profiles, in this boot's binning: weighed
    // against the exponential at the first block, once the noise is known.
    shape_bin_s_ = std::max(opt_.block_s, opt_.transient_settle_s / kMaxSettlingBins);
    shape_bins_ = shape_bin_s_ > 0
                      ? std::clamp(int(std::ceil(opt_.transient_settle_s / shape_bin_s_ - 1e-9)), 0, kMaxSettlingBins)
                      : 0;
    if (prior_.valid && opt_.learn_settling_shape)
        for (const SettlingProfile& p : prior_.settling_profiles) {
            if (p.bins != shape_bins_ || std::abs(p.bin_s - shape_bin_s_) > 1e-9) continue;  // not comparable
            bool full = true;
            for (int k = 0; k < shape_bins_; ++k) {
                const double v = p.var_rad2_s2[size_t(k)];
                full = full && v > 0 && std::isfinite(v) && p.offset_rad_s[size_t(k)].allFinite();
            }
            if (!full) continue;
            for (int k = 0; k < shape_bins_; ++k) {
                const size_t i = size_t(k);
                shape_v_sum_[i] += 3 * p.var_rad2_s2[i];
                for (int l = 0; l < shape_bins_; ++l)
                    shape_dd_sum_[i][size_t(l)] += p.offset_rad_s[i].dot(p.offset_rad_s[size_t(l)]);
            }
            shape_n_ += 3;
        }
    est_.bias_rad_s = bias_;
    est_.sigma_rad_s = P_.cwiseSqrt();
    est_.state = CalState::Prior;
    good_bias_ = bias_;
    good_P_ = P_;
}

int Calibrator::early_offset_boots() const {
    if (!prior_.valid) return 0;
    return int(std::count_if(prior_.early_offset_log_bfs.begin(), prior_.early_offset_log_bfs.end(),
                             [](double L) { return std::isfinite(L); }));
}

double learned_early_offset_probability(double assumed, double assumed_boots, const std::vector<double>& log_bfs) {
    if (!(assumed > 0)) return 0.0;  // off
    const double p0 = std::min(assumed, 1.0 - 1e-6);
    if (log_bfs.empty() || !(assumed_boots > 0)) return p0;
    // The posterior mean of p under Beta(a, b) times each boot's likelihood,
    // p B + (1 - p), by the midpoint rule in t = p^a: there the Beta's p^(a-1)
    // is flat, so a prior weight below one boot costs no accuracy.
    const double a = assumed_boots * p0, b = assumed_boots * (1 - p0);
    constexpr int kSteps = 2000;
    std::vector<double> factors;  // at startup only
    for (double L : log_bfs)
        if (std::isfinite(L)) factors.push_back(std::clamp(L, -kMaxEarlyOffsetLogBf, kMaxEarlyOffsetLogBf));
    const auto p_at = [&](int j) { return std::pow((j + 0.5) / kSteps, 1.0 / a); };
    std::vector<double> log_w(kSteps);
    double log_max = -INFINITY, sum = 0, sum_p = 0;
    for (int j = 0; j < kSteps; ++j) {
        const double p = p_at(j);
        double lw = (b - 1) * std::log1p(-std::min(p, 1.0 - 1e-12));
        for (double L : factors)  // log(p e^L + 1 - p), without overflow either way
            lw += L > 0 ? L + std::log(p + (1 - p) * std::exp(-L)) : std::log1p(p * std::expm1(L));
        log_w[size_t(j)] = lw;
        log_max = std::max(log_max, lw);
    }
    for (int j = 0; j < kSteps; ++j) {
        const double w = std::exp(log_w[size_t(j)] - log_max);
        sum += w;
        sum_p += w * p_at(j);
    }
    return std::clamp(sum_p / sum, 1e-6, 1.0 - 1e-6);
}

BootRecord boot_record(const BiasEstimate& e, double still_s, double unix_s, bool has_temp, double temp_c) {
    BootRecord b{e.has_own_bias ? e.own_bias_rad_s : e.bias_rad_s,
                 e.has_own_bias ? e.own_sigma_rad_s : e.sigma_rad_s,
                 temp_c,
                 has_temp,
                 unix_s,
                 still_s};
    b.has_transient = e.transient_modelled;
    b.transient_rad_s = e.transient_rad_s;
    b.transient_sigma_rad_s = e.transient_sigma_rad_s;
    b.has_early_offset = e.early_offset_measured;
    b.early_offset_log_bf = e.early_offset_log_bf;
    b.settling = e.settling;
    return b;
}

bool is_plausible(const Vec3& bias, const Vec3& sigma, double max_abs_bias_rad_s) {
    return bias.allFinite() && bias.cwiseAbs().maxCoeff() <= max_abs_bias_rad_s && sigma.allFinite() &&
           sigma.minCoeff() > 0;
}

void Calibrator::serve(int64_t t_ns) {
    if (prior_widen_at_ns_ != t_update_ns_) {
        Vec3 measured = Vec3::Ones();
        served_at(t_ns, est_.bias_rad_s, est_.sigma_rad_s, true, &measured);
        prior_widen_ = measured;
        prior_widen_at_ns_ = t_update_ns_;
    } else {
        served_at(t_ns, est_.bias_rad_s, est_.sigma_rad_s);
    }
    note_transient();
    note_own_bias();
}

// The filter's bias state with the prior divided out (both normal; the
// prior grown by the process noise as the state was). Where the data told
// next to nothing beside the prior, or a gate widened the state past it,
// this boot's still mean stands instead. Without a prior the estimate
// served is the boot's own already.
void Calibrator::note_own_bias() {
    est_.has_own_bias = false;
    if (est_.updates == 0 || !prior_.valid) return;
    const double floor2 = opt_.sigma_floor_rad_s() * opt_.sigma_floor_rad_s();
    const Vec3 Pp = est_prior_P_ + q2_ * std::max(0.0, double(t_update_ns_ - first_commit_ns_) * 1e-9);
    for (int a = 0; a < 3; ++a) {
        double m = 0, v = 0;
        if (const double info = 1.0 / P_[a] - 1.0 / Pp[a]; P_[a] > 0 && info * Pp[a] > 1e-3) {
            v = 1.0 / info;
            m = (bias_[a] / P_[a] - est_prior_bias_[a] / Pp[a]) * v;
        } else if (still_n_ > 0) {
            m = still_sum_[a] / still_n_;
            v = still_sample_var_ / still_n_;
        } else {
            return;
        }
        if (!std::isfinite(m) || !(v > 0) || !std::isfinite(v)) return;
        est_.own_bias_rad_s[a] = m;
        est_.own_sigma_rad_s[a] = std::sqrt(v + floor2);
    }
    est_.has_own_bias = true;
}

void Calibrator::served_at(int64_t t_ns, Vec3& bias, Vec3& sigma, bool with_held, Vec3* measure) const {
    const ShapeAt at = shape_now(t_ns);
    const double g = transient_weight_at(t_ns, at);
    bias = bias_ + g * transient_;
    Vec3 var = filter_var_at(t_ns, at, g);
    if (prior_.valid && still_n_ > 0 && prior_right_.minCoeff() < 1.0) {
        // The still mean alone, for where the prior was wrong; with the
        // prior's center as wide as its tail, for where the tail held it.
        const Vec3 grown = var_grown_since_first_block(t_ns);
        for (int a = 0; a < 3; ++a) {
            const double var_mean = still_sample_var_ / still_n_ + grown[a] + still_resid_n2_ / (still_n_ * still_n_);
            const double w = prior_right_[a], wt = prior_tail_[a], ww = 1 - w - wt, m = still_sum_[a] / still_n_;
            double mt = m, vt = var_mean;
            if (wt > 0) {
                const double Pt = est_prior_P_[a] + grown[a] + tail_excess_var_[a];
                mt = (m * Pt + est_prior_bias_[a] * var_mean) / (Pt + var_mean);
                vt = Pt * var_mean / (Pt + var_mean);
            }
            const double mix = w * bias[a] + wt * mt + ww * m;
            const double moments = w * (var[a] + (bias[a] - mix) * (bias[a] - mix)) +
                                   wt * (vt + (mt - mix) * (mt - mix)) + ww * (var_mean + (m - mix) * (m - mix));
            // Only while the still mean is mostly white noise: once the bias
            // has walked further than that, its mean lags and the prior's
            // hypotheses about it may split by the walk, not by a tail. (A
            // precaution: the walking devices of tests/sim "[sigma]" score
            // the same without it.)
            if (measure && grown[a] <= still_sample_var_ / still_n_) {
                const double ws[3] = {w, wt, ww}, ms[3] = {bias[a], mt, m}, vs[3] = {var[a], vt, var_mean};
                const double q = mixture_sigma_99(ws, ms, vs, 3, mix, moments);
                (*measure)[a] = moments > 0 && q * q > moments ? q * q / moments : 1.0;
            }
            var[a] = moments;
            bias[a] = mix;
        }
    } else if (prior_.valid && still_n_ == 0) {
        var += tail_probability_.cwiseProduct(tail_excess_var_);  // core and tail about one center
    }
    mix_early_offset(t_ns, bias, var);  // no-op until weigh_early_offset has data on both sides
    // The still samples not yet committed (the block held back, the one filling)
    // are served, not kept: a motion onset the detector sees late clears them.
    // Without them a first boot served nothing for its first second.
    Block held;
    held.n = (pending_valid_ ? pending_.n : 0) + current_.n;
    if (with_held && held.n >= 4) {
        held.sum = (pending_valid_ ? pending_.sum : Vec3::Zero()) + current_.sum;
        held.first_ns = pending_valid_ ? pending_.first_ns : current_.first_ns;
        held.last_ns = current_.n > 0 ? current_.last_ns : pending_.last_ns;
        const Vec3 z = held.sum / double(held.n);
        // The held samples saw more of the transient than is left now: their
        // mean is moved by the estimate of the difference, and is as uncertain
        // as that estimate.
        const double dg = transient_weight(held) - g;
        const double sw = white_noise_rad_s();
        const double floor2 = opt_.sigma_floor_rad_s() * opt_.sigma_floor_rad_s();
        if (z.allFinite() && z.cwiseAbs().maxCoeff() <= opt_.max_abs_bias_rad_s)
            for (int a = 0; a < 3; ++a) {
                const double R = sw * sw / double(held.n) + dg * dg * transient_var(a);
                const double K = var[a] / (var[a] + R);
                bias[a] += K * (z[a] - dg * transient_[a] - bias[a]);
                var[a] = std::max(var[a] * (1 - K), std::min(var[a], floor2));
            }
    }
    const Vec3 onset_due = neighbour_var(at, g, true);
    for (int a = 0; a < 3; ++a) var[a] = neighbour_mixture_var(at, g, a, var[a], onset_due[a]);
    if (const double extra = learned_shape_extra_share(); extra > 0 && g > 0)
        for (int a = 0; a < 3; ++a) var[a] += extra * (g * g * transient_var(a) + at.resid_var);
    if (const double offset_var = possible_shape_var(t_ns); offset_var > 0)
        for (int a = 0; a < 3; ++a) var[a] = possible_shape_mixture_var(var[a], offset_var);
    // Widened last: the bias served is the mixture's mean alone.
    sigma = var.cwiseProduct(measure ? *measure : prior_widen_).cwiseSqrt();
}

namespace {
// ln of how much more likely a difference d is under variance v1 (an offset
// added) than under v0 (none).
double offset_log_bf(double d, double v0, double v1) {
    return 0.5 * std::log(v0 / v1) + 0.5 * d * d * (1 / v0 - 1 / v1);
}
// The posterior probability of the offset, from p before the data.
double offset_posterior(double p, double log_bf) {
    return 1.0 / (1.0 + std::exp(-std::min(std::log(p / (1 - p)) + log_bf, 700.0)));
}
}  // namespace

double Calibrator::prior_believed(int axis, const Vec3& Pp) const {
    return prior_right_[axis] + prior_tail_[axis] * Pp[axis] / (Pp[axis] + tail_excess_var_[axis]);
}

// Once per block: how far the early mean stands from the settled one and the
// prior (as far as it is still believed), apart by the modelled transient's
// share (H0) or by an offset of the amplitude assumed too (H1), by Bayes'
// rule from early_offset_probability; and the estimate under H1: the settled
// data and the prior, the early ones as far as an offset leaves them any
// weight. With a good prior the settled side is known far better than by
// its own data. Before any settled data, weigh_offset_in_progress instead.
void Calibrator::weigh_early_offset(int64_t t_ns) {
    early_offset_w_.setZero();
    if (!(early_n_ > 0)) return;
    if (late_n_ == 0) {
        if (prior_.valid && in_progress_probability_ > 0)
            weigh_offset_in_progress(t_ns, std::min(in_progress_probability_, 1.0 - 1e-9));
        return;
    }
    if (!(early_offset_probability_ > 0)) return;
    const double p = std::min(early_offset_probability_, 1.0 - 1e-9);
    double log_bf_sum = 0;
    const double floor = opt_.sigma_floor_rad_s();
    const double dt_late = std::max(0.0, double(t_ns - late_first_ns_) * 1e-9);
    const double g_early = early_transient_weight_ / early_n_;
    const Vec3 Pp = est_prior_P_ + var_grown_since_first_block(t_ns);
    for (int a = 0; a < 3; ++a) {
        const double R_late = still_sample_var_ / late_n_ + q2_[a] * dt_late + floor * floor;
        const double A2 = transient_prior_used_[a];
        const double v_modelled = still_sample_var_ / early_n_ + floor * floor + g_early * g_early * A2 +
                                  early_resid_n2_ / (early_n_ * early_n_);
        const double v_offset = v_modelled + offset_prior_var_[a];
        const double m_early = early_sum_[a] / early_n_, m_late = late_sum_[a] / late_n_;
        // The settled side: the settled data and the prior as far as it is
        // still believed (its tail as a wider one).
        double m_ref = m_late, R_ref = R_late;
        const double believed = prior_believed(a, Pp);
        if (prior_.valid && believed > 1e-6) {
            const double vp = Pp[a] / believed;
            m_ref = (m_late * vp + est_prior_bias_[a] * R_late) / (R_late + vp);
            R_ref = R_late * vp / (R_late + vp);
        }
        const double d = m_early - m_ref, v0 = R_ref + v_modelled, v1 = R_ref + v_offset;
        const double log_bf = offset_log_bf(d, v0, v1);
        log_bf_sum += log_bf;
        early_offset_w_[a] = offset_posterior(p, log_bf);
        const double m = (m_ref * v_offset + m_early * R_ref) / (R_ref + v_offset),
                     v = R_ref * v_offset / (R_ref + v_offset);
        early_offset_bias_[a] = m;
        early_offset_var_[a] = v;
    }
    if (std::isfinite(log_bf_sum)) {
        est_.early_offset_measured = true;
        est_.early_offset_log_bf = std::clamp(log_bf_sum, -kMaxEarlyOffsetLogBf, kMaxEarlyOffsetLogBf);
    }
}

// Before the settle point there is no settled side to weigh the early data
// against, but a prior is one. The last early block (where an offset still
// in progress shows most; the samples held since join it as served_at
// serves them) stands from it by the modelled transient's share (H0), or by
// an offset of the assumed amplitude too that has not ended yet (H1). Under
// H1 the bias served is the bias and the offset together, as that block and
// the prior tell them. Not kept for the history: the settled comparison is
// the boot's measure.
void Calibrator::weigh_offset_in_progress(int64_t t_ns, double p) {
    const double floor = opt_.sigma_floor_rad_s();
    const double n = last_early_n_;
    if (!(n > 0)) return;
    const double g_recent = last_early_transient_weight_ / n;
    const Vec3 Pp = est_prior_P_ + var_grown_since_first_block(t_ns);
    for (int a = 0; a < 3; ++a) {
        const double believed = prior_believed(a, Pp);
        if (!(believed > 1e-6)) continue;
        const double vp = Pp[a] / believed;
        const double R_recent = still_sample_var_ / n + floor * floor;
        const double v0 = vp + R_recent + g_recent * g_recent * transient_prior_used_[a] + last_early_resid_;
        const double v1 = v0 + offset_prior_var_[a];
        const double d = last_early_sum_[a] / n - est_prior_bias_[a];
        early_offset_w_[a] = offset_posterior(p, offset_log_bf(d, v0, v1));
        // bias + offset: a prior of the prior's variance and the offset's, the recent mean its measure.
        const double v_sum = vp + offset_prior_var_[a];
        early_offset_bias_[a] = est_prior_bias_[a] + v_sum / (v_sum + R_recent) * d;
        early_offset_var_[a] = v_sum * R_recent / (v_sum + R_recent);
    }
}

void Calibrator::mix_early_offset(int64_t t_ns, Vec3& bias, Vec3& var) const {
    // H1's variance grows as the filter's does until the next block.
    const double dt = std::max(0.0, double(t_ns - t_update_ns_) * 1e-9);
    for (int a = 0; a < 3; ++a) {
        const double w = early_offset_w_[a];
        if (!(w > 1e-6)) continue;
        const double m = early_offset_bias_[a], v = early_offset_var_[a] + q2_[a] * dt;
        const double mix = (1 - w) * bias[a] + w * m;
        var[a] = (1 - w) * (var[a] + (bias[a] - mix) * (bias[a] - mix)) + w * (v + (m - mix) * (m - mix));
        bias[a] = mix;
    }
}

// B and K from the still data so far, each once it is known well enough: the
// sigma floor and the process noise follow them from now on.
void Calibrator::learn_noise_terms() {
    const AllanFit f = allan_.fit(opt_.learned_bias_instability_max_error);
    if (!b_told_ && opt_.learn_bias_instability && f.valid && f.bias_instability_rad_s > 0 &&
        f.bias_instability_rad_s <= opt_.max_abs_bias_rad_s) {
        opt_.bias_instability_rad_s = f.bias_instability_rad_s;
        b_learned_ = true;
    }
    if (!k_told_ && opt_.learn_rate_random_walk) {
        // A fit that drops the pooled K, or cannot pin it, leaves it as it was.
        if (f.rrw_known(opt_.learned_rrw_max_error) && f.rrw_rad_s_sqrt_s <= opt_.max_abs_bias_rad_s)
            opt_.rrw_rad_s_sqrt_s = f.rrw_rad_s_sqrt_s;
        rrw_axes_ = opt_.learn_rrw_per_axis ? learned_axes_rrw(f, opt_.rrw_rad_s_sqrt_s)
                                            : Vec3::Constant(opt_.rrw_rad_s_sqrt_s);
        k_learned_ = rrw_axes_.maxCoeff() > 0;
    }
    set_process_noise();
}

// Each axis takes the pooled K unless its own data say otherwise: its own K
// where it is known and the pooled one lies outside its 2-sigma range; where
// the axis walks clearly less, the pooled one cut to its own 3-sigma top.
Vec3 Calibrator::learned_axes_rrw(const AllanFit& f, double pooled_rad_s_sqrt_s) const {
    Vec3 k = Vec3::Constant(pooled_rad_s_sqrt_s);
    for (int a = 0; a < 3; ++a) {
        const double k2 = f.axis_rrw2_rad2_s3[a], s = f.axis_rrw2_sigma_rad2_s3[a], pooled2 = k[a] * k[a];
        if (!(s > 0) || !std::isfinite(k2)) continue;
        const bool known = k2 > 0 && s <= opt_.learned_rrw_max_error * k2;
        if (known && std::abs(pooled2 - k2) > 2 * s)
            k[a] = std::sqrt(k2);
        else if (pooled2 > k2 + 3 * s)
            k[a] = std::sqrt(std::max(0.0, k2 + 3 * s));
        k[a] = std::min(k[a], opt_.max_abs_bias_rad_s);
    }
    return k;
}

void Calibrator::keep_plausible(int64_t t_ns) {
    serve(t_ns);
    if (P_.allFinite() && P_.minCoeff() >= 0 && transient_.allFinite() &&
        is_plausible(est_.bias_rad_s, est_.sigma_rad_s, opt_.max_abs_bias_rad_s)) {
        good_bias_ = bias_;
        good_P_ = P_;
        return;
    }
    ++est_.rejected;
    bias_ = good_bias_;
    P_ = good_P_;
    transient_.setZero();
    P_cross_.setZero();
    serve(t_ns);
}

void Calibrator::set_state(CalState s) {
    if (est_.state != s) {
        est_.state = s;
        changed_ = true;
    }
}

Vec3 Calibrator::sigma_at(int64_t t_ns) const {
    Vec3 bias, sigma;
    served_at(t_ns, bias, sigma);
    return sigma;
}

Vec3 Calibrator::filter_var_at(int64_t t_ns, const ShapeAt& at, double g) const {
    const double dt = have_time_ ? std::max(0.0, double(t_ns - t_update_ns_) * 1e-9) : 0.0;
    // An offset new in the bin t_ns is in adds as it is.
    Vec3 var = P_ + q2_ * dt + flicker_var() + Vec3::Constant(at.resid_var);
    // What is left of the power-on transient, which the served bias carries:
    // before this boot's first measurement, its prior alone.
    if (g > 0) {
        const Vec3 end_due = neighbour_var(at, g, false);
        for (int a = 0; a < 3; ++a) {
            const double Pba = est_.updates == 0 ? 0.0 : P_cross_[a];
            const double own = var[a] + g * g * transient_var(a) + 2.0 * g * Pba;
            var[a] = std::max(neighbour_mixture_var(at, g, a, own, end_due[a]), P_[a]);
        }
    }
    return var;
}

// Near a neighbouring bin of a learned shape, the chance that its offset
// holds instead. The samples held are of this bin and the one before: they
// cannot tell whether an onset due in the next bin has come by now, so its
// share is added after them; the rest is weighed with them.
Vec3 Calibrator::neighbour_var(const ShapeAt& at, double g, bool onset) const {
    Vec3 var = Vec3::Zero();
    if (!shape_learned_ || !(g > 0) || at.onset != onset) return var;
    for (int a = 0; a < 3; ++a)
        var[a] = at.neighbour_resid_var + at.spread_sq * transient_var(a) + at.miss_sq * transient_[a] * transient_[a];
    return var;
}

// A neighbouring bin's offset holds on some boots and this bin's on the
// others: two offsets, not one normal, served with the sigma that puts 1 %
// beyond 2.58 of it as their mixture does (mixture_sigma_99), and never
// narrower than their moments ((rad/s)^2).
double Calibrator::neighbour_mixture_var(const ShapeAt& at, double g, int axis, double var, double added) const {
    const double moments = var + added;
    if (!(added > 0) || !(var > 0) || !(at.share > 0)) return moments;
    const double P = transient_var(axis), A = transient_[axis];
    const double ws[2] = {1 - at.share, at.share};
    const double ms[2] = {(at.weight_here - at.weight) * A, (at.weight_neighbour - at.weight) * A};
    const double vs[2] = {var, var + std::max(0.0, at.weight_neighbour * at.weight_neighbour - g * g) * P +
                                   at.neighbour_resid_var / at.share};
    const double q = mixture_sigma_99(ws, ms, vs, 2, 0.0, moments);
    return std::max(moments, q * q);
}

double Calibrator::transient_var(int axis) const {
    return est_.updates == 0 ? transient_prior_var(axis) : P_transient_[axis];
}

// What this boot's data alone say of the transient: the posterior without
// the prior it started from (precisions subtract), for the device's history.
void Calibrator::note_transient() {
    est_.transient_modelled = false;
    // Under a learned shape the amplitude is not the exponential's the history keeps.
    if (opt_.transient_sigmas <= 0 || opt_.transient_tau_s <= 0 || est_.updates == 0 || shape_learned_) return;
    for (int a = 0; a < 3; ++a) {
        const double post = P_transient_[a], prior = transient_prior_used_[a];
        const double info = 1.0 / post - 1.0 / prior;
        if (!(post > 0) || !(info * prior > 1e-3)) return;  // the data said next to nothing
        const double r = 1.0 / info;
        est_.transient_rad_s[a] = transient_[a] * r / post;
        est_.transient_sigma_rad_s[a] = std::sqrt(r);
    }
    est_.transient_modelled = true;
}

double Calibrator::assumed_transient_var() const {
    const double a_sigma = opt_.transient_sigmas * detector_.gyro_noise_rad_s() / std::sqrt(rate_hz_);
    return a_sigma * a_sigma;
}

double Calibrator::transient_prior_var(int axis) const {
    if (shape_learned_) return shape_var_;
    const double assumed = assumed_transient_var(), k0 = std::max(1e-3, opt_.transient_assumed_boots);
    if (!prior_.valid || prior_.transients.empty() || !(assumed > 0)) return assumed;
    // Each boot's m^2 - r is an unbiased measure of the amplitude's variance;
    // it counts by how much its data told beside the assumed amplitude.
    double sum = k0 * assumed, weight = k0;
    for (const auto& t : prior_.transients) {
        const double m = t.amplitude_rad_s[axis], r = t.var_rad2_s2[axis];
        const double w = (assumed / (assumed + r)) * (assumed / (assumed + r));
        sum += w * (m * m - r);
        weight += w;
    }
    return std::max(sum / weight, opt_.transient_floor_fraction * assumed);
}

namespace {
// Mean of exp(-t / tau) over [t1, t2) (-).
double exp_mean(double t1, double t2, double tau) {
    if (t1 > 40 * tau) return 0.0;
    return tau / (t2 - t1) * (std::exp(-t1 / tau) - std::exp(-t2 / tau));
}
}  // namespace

double Calibrator::transient_weight_at(int64_t t_ns, const ShapeAt& at) const {
    if (opt_.transient_sigmas <= 0 || opt_.transient_tau_s <= 0 || !have_time_) return 0.0;
    if (shape_learned_) return at.weight;
    const double t = std::max(0.0, double(t_ns - t_on_ns_) * 1e-9);
    return t > 40 * opt_.transient_tau_s ? 0.0 : std::exp(-t / opt_.transient_tau_s);
}

double Calibrator::transient_weight(const Block& b) const {
    if (opt_.transient_sigmas <= 0 || opt_.transient_tau_s <= 0) return 0.0;
    const double t1 = double(b.first_ns - t_on_ns_) * 1e-9;
    const double t2 = double(b.last_ns - t_on_ns_) * 1e-9 + 1.0 / rate_hz_;
    return shape_learned_ ? shape_weight(t1, t2) : exp_mean(t1, t2, opt_.transient_tau_s);
}

double Calibrator::shape_weight(double t1, double t2) const {
    const double bs = shape_bin_s_, end = bs * double(shape_bins_);
    t1 = std::max(t1, 0.0);
    if (!(t2 > t1) || t1 >= end) return 0.0;
    double sum = 0;
    for (int k = int(std::floor(t1 / bs)); k < shape_bins_ && double(k) * bs < t2; ++k) {
        const double lo = std::max(t1, double(k) * bs), hi = std::min(t2, double(k + 1) * bs);
        if (hi > lo) sum += (hi - lo) * shape_weight_[size_t(k)];
    }
    return sum / (t2 - t1);
}

// The earlier boots' profiles against what the exponential at the amplitude
// they taught leaves in each run of bins, with their noise: where one run's
// offsets stand beyond it by settling_shape_sigmas, the device settles
// otherwise.
// Their covariance (shrunk to the exponential's by transient_assumed_boots)
// then gives the shape as its leading component (a boot's one amplitude
// carries it), and what the shape leaves of each bin's variance is an offset
// new in that bin. Elsewhere the exponential stands, as on a device with no
// such boots.
void Calibrator::choose_settling_shape() {
    shape_learned_ = false;
    shape_deviate_ = NAN;
    shape_possible_ = 0;
    const int nb = shape_bins_;
    const double n = shape_n_;
    if (opt_.transient_sigmas <= 0 || opt_.transient_tau_s <= 0 || nb == 0 || !(n > 0)) return;
    const double exp_var = (transient_prior_var(0) + transient_prior_var(1) + transient_prior_var(2)) / 3.0;
    const double k0 = 3.0 * std::max(1e-3, opt_.transient_assumed_boots);  // an axis per boot
    std::array<double, kMaxSettlingBins> e{}, v{};
    for (int k = 0; k < nb; ++k) {
        const size_t i = size_t(k);
        e[i] = exp_mean(double(k) * shape_bin_s_, double(k + 1) * shape_bin_s_, opt_.transient_tau_s);
        v[i] = shape_v_sum_[i] / n;
        if (!(v[i] > 0)) return;
    }
    // Per run of neighbouring bins, how far the squares of the offsets'
    // sums stand beyond the exponential's: their sum over the run's noise
    // and exponential variance is chi-square of n degrees under it, taken to
    // a normal deviate by Wilson and Hilferty's cube root (good from n = 3).
    // A run, not one bin: an offset whose timing wanders from boot to boot
    // spreads over neighbouring bins, and their sum holds it all.
    double z_max = -INFINITY;
    const double h = 2.0 / (9.0 * n);
    for (int first = 0; first < nb; ++first) {
        double sum2 = 0, noise = 0, exp_sum = 0;
        for (int last = first; last < nb; ++last) {
            const size_t j = size_t(last);
            for (int k = first; k < last; ++k) sum2 += 2.0 * shape_dd_sum_[size_t(k)][j];
            sum2 += shape_dd_sum_[j][j];
            noise += v[j];
            exp_sum += e[j];
            const double chi2 = sum2 / (noise + exp_var * exp_sum * exp_sum);
            z_max = std::max(z_max, (std::cbrt(chi2 / n) - (1.0 - h)) / std::sqrt(h));
        }
    }
    if (std::isfinite(z_max)) shape_deviate_ = z_max;
    const double z_take = opt_.settling_shape_sigmas;
    const double z_possible = std::min(opt_.settling_shape_possible_sigmas, z_take);
    if (!(z_max > z_possible)) return;
    BinMatrix C{};
    for (int k = 0; k < nb; ++k) {
        const size_t i = size_t(k);
        for (int l = 0; l < nb; ++l) {
            const size_t j = size_t(l);
            C[i][j] = (k0 * exp_var * e[i] * e[j] + shape_dd_sum_[i][j] - (k == l ? n * v[i] : 0.0)) / (k0 + n);
        }
        C[i][i] = std::max(C[i][i], 0.0);
    }
    // The leading component, by power iteration from the diagonal's roots.
    std::array<double, kMaxSettlingBins> u{}, w{};
    for (int k = 0; k < nb; ++k) u[size_t(k)] = std::sqrt(C[size_t(k)][size_t(k)]) + 1e-30;
    double lambda = 0;
    for (int it = 0; it < 100; ++it) {
        double norm = 0;
        for (int k = 0; k < nb; ++k) {
            double x = 0;
            for (int l = 0; l < nb; ++l) x += C[size_t(k)][size_t(l)] * u[size_t(l)];
            w[size_t(k)] = x;
            norm += x * x;
        }
        norm = std::sqrt(norm);
        if (!(norm > 0) || !std::isfinite(norm)) return;
        for (int k = 0; k < nb; ++k) u[size_t(k)] = w[size_t(k)] / norm;
        lambda = norm;
    }
    int top = 0;
    for (int k = 1; k < nb; ++k)
        if (std::abs(u[size_t(k)]) > std::abs(u[size_t(top)])) top = k;
    const double u_top = u[size_t(top)];
    shape_var_ = std::max(lambda * u_top * u_top, opt_.transient_floor_fraction * assumed_transient_var());
    for (int k = 0; k < nb; ++k) {
        const size_t i = size_t(k);
        shape_weight_[i] = std::max(0.0, u[i] / u_top);  // an amplitude's sign is the boot's, not the bin's
        shape_resid_var_[i] = std::max(0.0, C[i][i] - shape_var_ * shape_weight_[i] * shape_weight_[i]);
    }
    if (z_max > z_take)
        shape_learned_ = true;
    else
        shape_possible_ = (z_max - z_possible) / (z_take - z_possible);
}

int Calibrator::settling_bin(double t_s) const {
    if (shape_bins_ == 0 || !std::isfinite(t_s)) return -1;
    const double k = std::floor(std::max(t_s, 0.0) / shape_bin_s_);
    return k < double(shape_bins_) ? int(k) : -1;
}

// A bin's weight and residual are its mean's, which stand for its middle:
// near its end an onset due in the next bin has come on some boots and not
// on others, and near its start an offset of the bin before may still be
// on. The sigma takes the chance that the neighbour's offset holds instead,
// by how near its middle is, and is never narrower than the bin's own. The
// first bin has none before it, and the last none after, past which a tail
// may yet hold.
Calibrator::ShapeAt Calibrator::shape_at(double t_s) const {
    ShapeAt at;
    const int k = settling_bin(t_s);
    if (k < 0) return at;
    const double middle = (double(k) + 0.5) * shape_bin_s_;
    int j = t_s >= middle ? k + 1 : k - 1;
    if (j < 0 || j >= shape_bins_) j = k;
    const double f = std::min(1.0, std::abs(t_s - middle) / shape_bin_s_);
    const double wk = shape_weight_[size_t(k)], wj = shape_weight_[size_t(j)];
    const double rk = shape_resid_var_[size_t(k)], rj = shape_resid_var_[size_t(j)];
    // Toward a larger offset, the one served moves toward it as well: an
    // onset is taken as it comes, a peak is not shaved.
    const double m = wk + f * std::max(0.0, wj - wk);
    at.weight = m;
    at.spread_sq = std::max(0.0, (1 - f) * wk * wk + f * wj * wj - m * m);
    at.miss_sq = (1 - f) * (wk - m) * (wk - m) + f * (wj - m) * (wj - m);
    at.resid_var = rk;
    at.neighbour_resid_var = f * std::max(0.0, rj - rk);
    at.onset = j > k && wj > wk;
    at.share = f;
    at.weight_here = wk;
    at.weight_neighbour = wj;
    return at;
}

Calibrator::ShapeAt Calibrator::shape_now(int64_t t_ns) const {
    if (!shape_learned_ || !have_time_) return {};
    return shape_at(std::max(0.0, double(t_ns - t_on_ns_) * 1e-9));
}

// Where a shape is possible but not learned, the variance of the offset it
// would carry at t_ns before any data: the exponential's estimate is served,
// and this is what it may miss.
double Calibrator::possible_shape_var(int64_t t_ns) const {
    if (shape_learned_ || !(shape_possible_ > 0) || !have_time_) return 0.0;
    const ShapeAt at = shape_at(std::max(0.0, double(t_ns - t_on_ns_) * 1e-9));
    const double w2 = at.weight * at.weight + at.spread_sq;
    return shape_var_ * w2 + at.resid_var + at.neighbour_resid_var;
}

// A learned shape's variances are estimated from its boots' axes (nu of
// them): a new boot's offset is a Student t's of nu degrees of freedom about
// them, whose variance is nu / (nu - 2) times theirs. The sigma takes that
// much more of the shape's part; the filter, and so the bias served, does not.
double Calibrator::learned_shape_extra_share() const {
    const double nu = shape_n_;
    return shape_learned_ && nu > 2 ? 2.0 / (nu - 2.0) : 0.0;
}

// The shape's offset holds on its share of boots and not on the others: two
// normals about the bias served, not one, served as a neighbour's are (the
// 1 % beyond 2.58 sigmas of their mixture, never narrower than its moments).
// At a share of a fifth and an offset 25 times var, the moments alone
// leave 3 % beyond 3 sigma.
double Calibrator::possible_shape_mixture_var(double var, double offset_var) const {
    const double moments = var + shape_possible_ * offset_var;
    if (!(var > 0) || !(offset_var > 0) || !(shape_possible_ > 0)) return moments;
    const double ws[2] = {1 - shape_possible_, shape_possible_}, ms[2] = {0.0, 0.0};
    const double vs[2] = {var, var + offset_var};
    const double q = mixture_sigma_99(ws, ms, vs, 2, 0.0, moments);
    return std::max(moments, q * q);
}

double Calibrator::resid_var(const Block& b) const {
    if (!shape_learned_) return 0.0;
    const int k = settling_bin((double(b.first_ns - t_on_ns_) + double(b.last_ns - t_on_ns_)) * 0.5e-9);
    return k < 0 ? 0.0 : shape_resid_var_[size_t(k)];
}

// The early bins' means against the settled data's, each with its noise.
void Calibrator::note_settling() {
    est_.settling = SettlingProfile{};
    if (!(settled_n_ > 0) || shape_bins_ == 0) return;
    const double floor = opt_.sigma_floor_rad_s();
    const Vec3 m_late = settled_sum_ / settled_n_;
    bool any = false;
    for (int k = 0; k < shape_bins_; ++k) {
        const size_t i = size_t(k);
        if (!(bin_n_[i] > 0)) continue;
        est_.settling.offset_rad_s[i] = bin_sum_[i] / bin_n_[i] - m_late;
        est_.settling.var_rad2_s2[i] = still_sample_var_ / bin_n_[i] + still_sample_var_ / settled_n_ + floor * floor;
        any = true;
    }
    if (!any || !m_late.allFinite()) {
        est_.settling = SettlingProfile{};
        return;
    }
    est_.settling.bin_s = shape_bin_s_;
    est_.settling.bins = shape_bins_;
}

void Calibrator::commit(const Block& b, int64_t t_ns) {
    const Vec3 z = b.sum / double(b.n);
    if (!z.allFinite() || z.cwiseAbs().maxCoeff() > opt_.max_abs_bias_rad_s) {
        ++est_.rejected;
        return;
    }
    const double sw = white_noise_rad_s();
    if (est_.updates == 0) {  // the prior as it stood before this boot's data, for the CNN fusion
        est_prior_bias_ = bias_;
        est_prior_P_ = P_;
        // The transient's prior, scaled to this device's noise as the detector measured it.
        transient_.setZero();
        P_cross_.setZero();
        choose_settling_shape();
        for (int a = 0; a < 3; ++a) P_transient_[a] = transient_prior_used_[a] = transient_prior_var(a);
        // An offset is not the exponential: however small an exponential the
        // device's boots taught, the offset weighed is at least the one assumed.
        offset_prior_var_ = transient_prior_used_.cwiseMax(Vec3::Constant(assumed_transient_var()));
        still_sum_.setZero();
        still_n_ = 0;
        still_transient_weight_ = 0;
        first_commit_ns_ = t_ns;
        prior_right_ = Vec3::Ones();
        prior_tail_.setZero();
        early_sum_.setZero();
        late_sum_.setZero();
        early_n_ = early_transient_weight_ = late_n_ = 0;
        last_early_sum_.setZero();
        last_early_n_ = last_early_transient_weight_ = 0;
        est_.early_offset_measured = false;
        est_.early_offset_log_bf = 0;
        bin_sum_.fill(Vec3::Zero());
        bin_n_.fill(0.0);
        settled_sum_.setZero();
        settled_n_ = 0;
        est_.settling = SettlingProfile{};
        still_resid_n2_ = early_resid_n2_ = last_early_resid_ = 0;
    }
    // An offset new in this block's bin is noise to the bias and the amplitude.
    const double resid = resid_var(b);
    const Vec3 R = Vec3::Constant(sw * sw / double(b.n) + resid);
    const double dt = have_time_ ? std::max(0.0, double(t_ns - t_update_ns_) * 1e-9) : 0.0;
    P_ += q2_ * dt;
    const double g = transient_weight(b);
    for (int a = 0; a < 3; ++a) {
        if (g <= 1e-9) {
            fuse_gated(bias_[a], P_[a], z[a], R[a], opt_.block_gate_sigmas);
            continue;
        }
        // Measurement z = bias + g * amplitude + noise: a two-state update, gated as fuse_gated is.
        double& Pbb = P_[a];
        double& Pba = P_cross_[a];
        double& Paa = P_transient_[a];
        const double innov = z[a] - bias_[a] - g * transient_[a];
        double S = Pbb + 2 * g * Pba + g * g * Paa + R[a];
        if (innov * innov > opt_.block_gate_sigmas * opt_.block_gate_sigmas * S) {
            Pbb += innov * innov - S;
            S = innov * innov;
        }
        const double Kb = (Pbb + g * Pba) / S, Ka = (Pba + g * Paa) / S;
        bias_[a] += Kb * innov;
        transient_[a] += Ka * innov;
        const double Pbb1 = Pbb - Kb * Kb * S, Pba1 = Pba - Kb * Ka * S, Paa1 = Paa - Ka * Ka * S;
        Pbb = std::max(Pbb1, 0.0);
        Pba = Pba1;
        Paa = std::max(Paa1, 0.0);
    }
    still_sum_ += b.sum;
    still_n_ += double(b.n);
    if (double(b.last_ns - t_on_ns_) * 1e-9 <= opt_.transient_settle_s) {
        early_sum_ += b.sum;
        early_n_ += double(b.n);
        early_transient_weight_ += g * double(b.n);
        last_early_sum_ = b.sum;
        last_early_n_ = double(b.n);
        last_early_transient_weight_ = g * double(b.n);
        early_resid_n2_ += double(b.n) * double(b.n) * resid;
        last_early_resid_ = resid;
    } else {
        if (late_n_ == 0) late_first_ns_ = b.first_ns;
        late_sum_ += b.sum;
        late_n_ += double(b.n);
    }
    // The settling profile's bins by the block's middle (a bin is a block
    // wide or more), and its settled side after them.
    if (shape_bins_ > 0) {
        const double mid_s = (double(b.first_ns - t_on_ns_) + double(b.last_ns - t_on_ns_)) * 0.5e-9;
        if (const int k = settling_bin(mid_s); k >= 0) {
            bin_sum_[size_t(k)] += b.sum;
            bin_n_[size_t(k)] += double(b.n);
        } else {
            settled_sum_ += b.sum;
            settled_n_ += double(b.n);
        }
    }
    still_transient_weight_ += g * double(b.n);
    still_resid_n2_ += double(b.n) * double(b.n) * resid;
    still_sample_var_ = sw * sw;
    if (prior_.valid) weigh_prior(t_ns);
    weigh_early_offset(t_ns);
    note_settling();
    t_update_ns_ = t_ns;
    have_time_ = true;
    last_span_ = {b.first_ns, b.last_ns};
    if (est_.method != BiasMethod::Cnn && est_.method != BiasMethod::Fused)
        est_.method = prior_.valid ? BiasMethod::Kalman : BiasMethod::Mean;
    est_.still_s += double(b.n) / rate_hz_;
    ++est_.updates;
}

double Calibrator::white_noise_rad_s() const { return detector_.gyro_noise_rad_s() * opt_.white_noise_margin; }

Vec3 Calibrator::var_grown_since_first_block(int64_t t_ns) const {
    const double dt = std::max(0.0, double(t_ns - first_commit_ns_) * 1e-9);
    return q2_ * dt + flicker_var();
}

// The flicker an estimate cannot follow: the faster of its scales average out
// of the estimate but not out of the bias it is scored against, so the
// longer the estimate averages, the more scales it misses. The filter
// averages this boot's still data, but no longer back than its random walk
// lets it: sqrt(R / q) for white noise R per second.
Vec3 Calibrator::flicker_var() const {
    const double floor = opt_.sigma_floor_rad_s();
    Vec3 var = Vec3::Constant(floor * floor);
    if (!(est_.still_s > 0) || !(still_sample_var_ > 0)) return var;
    for (int a = 0; a < 3; ++a) {
        const double window_s = q2_[a] > 0 ? std::sqrt(still_sample_var_ / rate_hz_ / q2_[a]) : est_.still_s;
        const double span_s = std::min(est_.still_s, window_s);
        if (span_s > 1.0)
            var[a] *= std::max(1.0, opt_.flicker_var_at_1s + opt_.flicker_var_per_ln_s * std::log(span_s));
    }
    return var;
}

// How likely this boot's still mean is if the prior was right (its variance
// grown since), if its tail held it (wider by the tail's excess), and if it
// was wrong (as wide as knowing nothing): Bayes' rule on the three, from
// the prior_wrong_probability and the tail's probability before any data.
void Calibrator::weigh_prior(int64_t t_ns) {
    const double R_mean = still_sample_var_ / still_n_;
    const double P_wide = opt_.unknown_bias_sigma_rad_s * opt_.unknown_bias_sigma_rad_s;
    const Vec3 Pp = est_prior_P_ + var_grown_since_first_block(t_ns);
    const double p_wrong = std::clamp(opt_.prior_wrong_probability, 1e-12, 1.0 - 1e-12);
    // The still mean carries the transient too, by its mean weight over those samples.
    const double w_tr = still_transient_weight_ / still_n_;
    for (int a = 0; a < 3; ++a) {
        const double off = still_sum_[a] / still_n_ - est_prior_bias_[a];
        const double R = R_mean + w_tr * w_tr * transient_prior_used_[a] + still_resid_n2_ / (still_n_ * still_n_);
        const double q = tail_probability_[a];
        const double v[3] = {Pp[a] + R, Pp[a] + tail_excess_var_[a] + R, P_wide + R};
        const double p[3] = {(1 - p_wrong) * (1 - q), (1 - p_wrong) * q, p_wrong};
        double log_l[3], top = -std::numeric_limits<double>::infinity();
        for (int h = 0; h < 3; ++h) {
            log_l[h] = p[h] > 0 ? std::log(p[h]) - 0.5 * (off * off / v[h] + std::log(v[h]))
                                : -std::numeric_limits<double>::infinity();
            top = std::max(top, log_l[h]);
        }
        double post[3], total = 0;
        for (int h = 0; h < 3; ++h) total += post[h] = std::exp(log_l[h] - top);
        prior_right_[a] = post[0] / total;
        prior_tail_[a] = post[1] / total;
    }
}

bool Calibrator::update(const ImuSample& s) {
    changed_ = false;
    if (!s.gyro_rad_s.allFinite()) {
        ++est_.rejected;
        return false;
    }
    if (s.has_temp && est_.updates == 0 && prior_.valid && prior_.has_temp_model) apply_temperature_prior(s.temp_c);
    const StillDecision d = detector_.update(s);
    last_decision_ = d;
    if (allan_.add(s.gyro_rad_s, d.still) &&
        ((!b_told_ && opt_.learn_bias_instability) || (!k_told_ && opt_.learn_rate_random_walk)))
        learn_noise_terms();
    est_.still = d.still;
    if (!have_time_) {
        t_update_ns_ = s.t_ns;
        t_on_ns_ = s.t_ns;
        have_time_ = true;
    }

    // Clear motion seen: its slow tail may pass the next windows, so only a
    // power-up from rest looks back. (A window failing by a little is mostly
    // noise measured low so early, not motion.)
    if (d.strong_motion || detector_.hinted()) look_back_ = false;
    // The shape the device's boots taught is chosen at the first still
    // sample, on the noise measured so far, so the sigma served before this
    // boot's first block takes it too; that block chooses again.
    if (d.still && !shape_chosen_ && est_.updates == 0) {
        choose_settling_shape();
        shape_chosen_ = true;
    }
    if (d.still && !was_still_ && look_back_ && !detector_.hinted()) {
        // Power-up from rest: the windows that turned still covered these samples too.
        const size_t cap = recent_g_.size();
        for (size_t k = 0; k < recent_n_; ++k) {
            const size_t i = (recent_head_ + cap - recent_n_ + k) % cap;
            add_still(recent_g_[i], recent_t_[i]);
        }
    }
    was_still_ = d.still;
    if (d.still) {
        add_still(s.gyro_rad_s, s.t_ns);
    } else {
        current_.clear();
        pending_valid_ = false;
    }
    remember(s);

    const bool calibrated_once = is_calibrated(est_.state);
    // The states follow what is committed: held samples may yet be motion.
    Vec3 committed_bias, sigma;
    served_at(s.t_ns, committed_bias, sigma, false);
    if (!calibrated_once) {
        // A good prior finishes early: once sigma is what a calib_window_s mean
        // alone would reach, waiting longer adds nothing the refining won't.
        const double sigma_goal = white_noise_rad_s() / std::sqrt(opt_.calib_window_s * rate_hz_);
        const bool good_enough = prior_.valid && est_.updates > 0 && est_.still_s + 1e-9 >= opt_.min_calib_s &&
                                 sigma.maxCoeff() <= sigma_goal;
        if (est_.still_s + 1e-9 >= opt_.calib_window_s || good_enough) {
            run_cnn();
            set_state(CalState::Calibrated);
            refining_ = true;
        } else if (d.still) {
            set_state(CalState::Calibrating);
        } else if (d.ready) {
            set_state(CalState::WaitingStill);
        }
    } else if (d.still) {
        if (est_.state == CalState::Moving) set_state(CalState::Tracking);
    } else {
        set_state(CalState::Moving);
    }
    if (refining_ && (sigma.maxCoeff() <= opt_.target_sigma_rad_s || !d.still)) {
        refining_ = false;
        calibration_done_ = true;
        changed_ = true;
    }
    keep_plausible(s.t_ns);
    return changed_;
}

void Calibrator::add_still(const Vec3& g, int64_t t_ns) {
    if (current_.n == 0) current_.first_ns = t_ns;
    current_.last_ns = t_ns;
    if (cnn_) block_raw_[cur_raw_][size_t(current_.n)] = g;
    current_.sum += g;
    ++current_.n;
    if (current_.n < block_n_) return;
    if (pending_valid_) {
        commit(pending_, t_ns);
        // Keep the committed raw samples for the CNN's first window.
        if (cnn_ && first_n_ + size_t(pending_.n) <= first_window_.size() && !is_calibrated(est_.state)) {
            const auto& raw = block_raw_[1 - cur_raw_];
            std::copy(raw.begin(), raw.begin() + pending_.n, first_window_.begin() + long(first_n_));
            first_n_ += size_t(pending_.n);
        }
    }
    pending_ = current_;
    pending_valid_ = true;
    current_.clear();
    cur_raw_ = 1 - cur_raw_;
}

void Calibrator::remember(const ImuSample& s) {
    const size_t cap = recent_g_.size();
    if (cap == 0) return;
    recent_g_[recent_head_] = s.gyro_rad_s;
    recent_t_[recent_head_] = s.t_ns;
    recent_head_ = (recent_head_ + 1) % cap;
    recent_n_ = std::min(recent_n_ + 1, cap);
}

// The first still window through the CNN: restart from the prior and fuse the
// CNN's estimate by sigma, replacing the block means of the same samples.
void Calibrator::run_cnn() {
    if (!cnn_ || first_n_ == 0) return;
    WindowEstimate w;
    if (!cnn_->estimate(std::span<const Vec3>(first_window_.data(), first_n_), rate_hz_, w)) return;
    if (!cnn_->last_disturbed()) {
        // The CNN saw clean noise, where its answer is the window mean: the block
        // estimate already is that, fused with the prior and the transient modelled.
        est_.method = prior_.valid ? BiasMethod::Fused : BiasMethod::Cnn;
        return;
    }
    if (!w.bias_rad_s.allFinite() || w.bias_rad_s.cwiseAbs().maxCoeff() > opt_.max_abs_bias_rad_s) {
        ++est_.rejected;
        return;
    }
    Vec3 x = prior_.valid ? est_prior_bias_ : w.bias_rad_s;
    Vec3 P = prior_.valid ? est_prior_P_ : Vec3::Constant(1e300);
    for (int a = 0; a < 3; ++a) {
        if (prior_.valid)
            fuse_gated(x[a], P[a], w.bias_rad_s[a], w.sigma_rad_s[a] * w.sigma_rad_s[a]);
        else
            P[a] = w.sigma_rad_s[a] * w.sigma_rad_s[a];
    }
    bias_ = x;
    P_ = P;
    P_cross_.setZero();  // the CNN's estimate replaces the blocks', and with them their link to the transient
    est_.method = prior_.valid ? BiasMethod::Fused : BiasMethod::Cnn;
}

// Until this boot has a measurement, the prior follows the temperature.
void Calibrator::apply_temperature_prior(double temp_c) {
    const double dT = temp_c - prior_.temp_ref_c;
    bias_ = prior_.bias_rad_s + prior_.temp_slope_rad_s_per_c * dT;
    // A tail's core, as the constructor took it.
    P_ = prior_.sigma_rad_s.cwiseAbs2() - single_normal_excess_var_ + (prior_.temp_slope_sigma * dT).cwiseAbs2();
}

bool Calibrator::take_calibration_done() {
    const bool done = calibration_done_;
    calibration_done_ = false;
    return done;
}

void Calibrator::recalibrate() {
    const double s0 = prior_.valid ? prior_.sigma_rad_s.maxCoeff() : opt_.unknown_bias_sigma_rad_s;
    P_ = P_.cwiseMax(Vec3::Constant(s0 * s0));
    est_.still_s = 0;
    est_.updates = 0;
    current_.clear();
    pending_valid_ = false;
    refining_ = false;
    first_n_ = 0;
    recent_n_ = 0;
    was_still_ = false;
    look_back_ = false;  // the platform may just have stopped: as after motion
    detector_.reset();
    set_state(CalState::Prior);
}

}  // namespace gyrod
