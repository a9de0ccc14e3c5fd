#include "model/lab/evaluation.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <span>

#include "model/estimators.h"
#include "model/prior.h"

namespace gyrod {

std::string window_key(double t) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", t);
    return buf;
}

bool is_known_method(const std::string& m) {
    return m == "mean" || m == "median" || m == "huber" || m == "kalman" || m == "cnn" || m == "fused";
}

namespace {

struct Scorer {
    double sum_sq = 0;  // (rad/s)^2, summed norm^2
    size_t n = 0;
    double drift_sum_sq = 0;  // rad^2, summed norm^2 of the integrated angle
    size_t drift_n = 0;
    void add(const Vec3& err) {
        sum_sq += err.squaredNorm();
        ++n;
    }
    void add_drift(const Vec3& angle_rad) {
        drift_sum_sq += angle_rad.squaredNorm();
        ++drift_n;
    }
    double rmse_mrad_s() const { return n ? std::sqrt(sum_sq / double(n)) * 1e3 : 0; }
    std::optional<double> drift_deg() const {
        if (drift_n == 0) return std::nullopt;
        return std::sqrt(drift_sum_sq / double(drift_n)) * 180.0 / M_PI;
    }
};

// Prefix sums of a recording's rates, so the angle over any span is O(1).
std::vector<Vec3> prefix_sums(const std::vector<Vec3>& g) {
    std::vector<Vec3> p(g.size() + 1, Vec3::Zero());
    for (size_t i = 0; i < g.size(); ++i) p[i + 1] = p[i] + g[i];
    return p;
}

// Estimate from one window with one method. `prior` is used by kalman only.
Vec3 estimate(const std::string& method, std::span<const Vec3> w, double rate_hz, const BiasPrior& prior, CnnModel* cnn,
              std::vector<double>& scratch) {
    if (method == "median") return estimate_median(w, scratch).bias_rad_s;
    if (method == "huber") return estimate_huber(w, scratch).bias_rad_s;
    WindowEstimate m = estimate_mean(w);
    if ((method == "cnn" || method == "fused") && cnn) {
        WindowEstimate c;
        if (cnn->estimate(w, rate_hz, c)) m = c;  // a window the CNN cannot take falls back to the mean
        if (method == "cnn") return m.bias_rad_s;
    }
    if ((method != "kalman" && method != "fused") || !prior.valid) return m.bias_rad_s;
    // One Kalman update of the prior with the window mean = inverse-variance fusion.
    Vec3 out = prior.bias_rad_s;
    for (int a = 0; a < 3; ++a) {
        double P = prior.sigma_rad_s[a] * prior.sigma_rad_s[a];
        fuse_gated(out[a], P, m.bias_rad_s[a], m.sigma_rad_s[a] * m.sigma_rad_s[a]);
    }
    return out;
}

// Window starts for a protocol: all non-overlapping windows, or the first one.
std::vector<size_t> window_starts(size_t len, size_t win, bool power_up) {
    std::vector<size_t> s;
    if (win == 0 || win > len) return s;
    if (power_up) return {0};
    for (size_t i = 0; i + win <= len; i += win) s.push_back(i);
    return s;
}

}  // namespace

namespace {
Status validate(const std::vector<EvalRecording>& recs, const EvalOptions& opt) {
    if (recs.empty()) return make_error(EINVAL, "no recordings to evaluate");
    for (const auto& m : opt.methods)
        if (!is_known_method(m))
            return make_error(EINVAL, "unknown method '" + m + "' (mean, median, huber, kalman, cnn, fused)");
        else if ((m == "cnn" || m == "fused") && !opt.cnn)
            return make_error(EINVAL, "method '" + m + "' needs a weight file");
    for (double t : opt.windows_s)
        if (!(t > 0)) return make_error(EINVAL, "window lengths must be positive");
    for (const auto& r : recs)
        if (r.rate_hz <= 0 || r.gyro_rad_s.size() < 2) return make_error(EINVAL, "a recording is empty or has no rate");
    return Ok{};
}

// The label of each recording: its known bias, else its long-window mean.
std::vector<Vec3> labels_of(const std::vector<EvalRecording>& recs, const EvalOptions& opt) {
    std::vector<Vec3> labels;
    for (const auto& r : recs) {
        size_t n = r.gyro_rad_s.size();
        if (opt.label_seconds > 0) n = std::min(n, size_t(opt.label_seconds * r.rate_hz));
        labels.push_back(r.label_rad_s ? *r.label_rad_s
                                       : estimate_mean(std::span<const Vec3>(r.gyro_rad_s.data(), n)).bias_rad_s);
    }
    return labels;
}

// Priors per recording, from the labels of up to prior_boots earlier ones.
std::vector<BiasPrior> priors_of(const std::vector<Vec3>& labels, const EvalOptions& opt) {
    std::vector<BiasPrior> priors(labels.size());
    if (opt.prior_boots <= 0) return priors;
    PriorOptions po;
    po.default_repeatability_rad_s = opt.default_repeatability_rad_s;
    for (size_t i = 0; i < labels.size(); ++i) {
        std::vector<BootRecord> hist;
        for (size_t j = i >= size_t(opt.prior_boots) ? i - size_t(opt.prior_boots) : 0; j < i; ++j)
            hist.push_back({labels[j], Vec3::Constant(1e-5), 0, false, 0, 0});
        priors[i] = prior_from_history(hist, po);
    }
    return priors;
}

// Scores every method and T for one protocol (all windows, or the power-up one).
class ProtocolScorer {
public:
    ProtocolScorer(const std::vector<EvalRecording>& recs, const std::vector<Vec3>& labels,
                   const std::vector<BiasPrior>& priors, const EvalOptions& opt, bool power_up)
        : recs_(recs), labels_(labels), priors_(priors), opt_(opt), power_up_(power_up) {
        for (const auto& r : recs) prefix_.push_back(prefix_sums(r.gyro_rad_s));
        double shortest_s = 1e300;
        for (const auto& r : recs) shortest_s = std::min(shortest_s, double(r.gyro_rad_s.size()) / r.rate_hz);
        // The mean's RMSE over a grid of T, for the equivalent averaging time.
        for (double t = 0.1; t <= std::min(60.0, shortest_s / 2) * 1.0001; t *= 1.25) grid_.push_back(t);
        for (double t : grid_) grid_rmse_.push_back(score("mean", t).rmse_mrad_s());
    }

    void fill(std::map<std::string, std::map<std::string, EvalCell>>& table) {
        for (double t : opt_.windows_s) {
            const Scorer base = score("mean", t);
            for (const auto& m : opt_.methods) {
                const Scorer sc = m == "mean" ? base : score(m, t);
                EvalCell cell;
                cell.windows = sc.n;
                cell.rmse_mrad_s = sc.rmse_mrad_s();
                cell.gamma_pct = base.rmse_mrad_s() > 0 ? cell.rmse_mrad_s / base.rmse_mrad_s() * 100 : 0;
                cell.equiv_s = m == "mean" ? std::optional<double>(t) : equivalent_s(cell.rmse_mrad_s);
                cell.drift_deg = sc.drift_deg();
                cell.drift_windows = sc.drift_n;
                if (sc.n > 0) table[m][window_key(t)] = cell;
            }
        }
    }

private:
    Scorer score(const std::string& method, double t) {
        Scorer sc;
        for (size_t i = size_t(std::max(0, opt_.min_prior_boots)); i < recs_.size(); ++i) {
            const auto& g = recs_[i].gyro_rad_s;
            const size_t win = size_t(std::llround(t * recs_[i].rate_hz));
            const size_t horizon = size_t(std::llround(opt_.drift_horizon_s * recs_[i].rate_hz));
            for (size_t s : window_starts(g.size(), win, power_up_)) {
                const Vec3 bias = estimate(method, std::span<const Vec3>(g.data() + s, win), recs_[i].rate_hz,
                                           priors_[i], opt_.cnn, scratch_);
                sc.add(bias - labels_[i]);
                // The corrected rate integrated over the horizon after the window.
                if (horizon > 0 && s + win + horizon <= g.size()) {
                    const Vec3 sum = prefix_[i][s + win + horizon] - prefix_[i][s + win];
                    sc.add_drift((sum - double(horizon) * bias) / recs_[i].rate_hz);
                }
            }
        }
        return sc;
    }

    // The first crossing of the (noisy, mostly decreasing) mean curve; log-log interpolation.
    std::optional<double> equivalent_s(double rmse) const {
        for (size_t k = 1; k < grid_.size(); ++k) {
            const double a = grid_rmse_[k - 1], b = grid_rmse_[k];
            if ((a - rmse) * (b - rmse) <= 0 && a > 0 && b > 0 && a != b) {
                const double f = std::log(rmse / a) / std::log(b / a);
                return grid_[k - 1] * std::pow(grid_[k] / grid_[k - 1], f);
            }
        }
        return std::nullopt;
    }

    const std::vector<EvalRecording>& recs_;
    const std::vector<Vec3>& labels_;
    const std::vector<BiasPrior>& priors_;
    const EvalOptions& opt_;
    bool power_up_;
    std::vector<std::vector<Vec3>> prefix_;
    std::vector<double> grid_, grid_rmse_, scratch_;
};
}  // namespace

Result<EvalResult> evaluate(const std::vector<EvalRecording>& recs, const EvalOptions& opt) {
    if (auto st = validate(recs, opt); !st.ok()) return st.error();
    const std::vector<Vec3> labels = labels_of(recs, opt);
    const std::vector<BiasPrior> priors = priors_of(labels, opt);
    EvalResult out;
    out.recordings = recs.size();
    for (const bool power_up : {false, true})
        ProtocolScorer(recs, labels, priors, opt, power_up).fill(out.protocols[power_up ? "power-up" : "all"]);
    return out;
}

}  // namespace gyrod
