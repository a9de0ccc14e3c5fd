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
    void add(const Vec3& err) {
        sum_sq += err.squaredNorm();
        ++n;
    }
    double rmse_mrad_s() const { return n ? std::sqrt(sum_sq / double(n)) * 1e3 : 0; }
};

// Estimate from one window with one method. `prior` is used by kalman only.
Vec3 estimate(const std::string& method, std::span<const Vec3> w, double rate_hz, const BiasPrior& prior,
              CnnModel* cnn, std::vector<double>& scratch) {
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

Result<EvalResult> evaluate(const std::vector<EvalRecording>& recs, const EvalOptions& opt) {
    if (recs.empty()) return make_error(EINVAL, "no recordings to evaluate");
    for (const auto& m : opt.methods)
        if (!is_known_method(m))
            return make_error(EINVAL, "unknown method '" + m + "' (mean, median, huber, kalman, cnn, fused)");
        else if ((m == "cnn" || m == "fused") && !opt.cnn)
            return make_error(EINVAL, "method '" + m + "' needs a weight file");
    for (double t : opt.windows_s)
        if (!(t > 0)) return make_error(EINVAL, "window lengths must be positive");

    // Labels: the long-window mean of each recording.
    std::vector<Vec3> labels;
    double shortest_s = 1e300;
    for (const auto& r : recs) {
        if (r.rate_hz <= 0 || r.gyro_rad_s.size() < 2) return make_error(EINVAL, "a recording is empty or has no rate");
        size_t n = r.gyro_rad_s.size();
        if (opt.label_seconds > 0) n = std::min(n, size_t(opt.label_seconds * r.rate_hz));
        labels.push_back(r.label_rad_s ? *r.label_rad_s
                                       : estimate_mean(std::span<const Vec3>(r.gyro_rad_s.data(), n)).bias_rad_s);
        shortest_s = std::min(shortest_s, double(r.gyro_rad_s.size()) / r.rate_hz);
    }
    // Priors per recording, from the labels of up to prior_boots earlier ones.
    std::vector<BiasPrior> priors(recs.size());
    if (opt.prior_boots > 0) {
        PriorOptions po;
        po.default_repeatability_rad_s = opt.default_repeatability_rad_s;
        for (size_t i = 0; i < recs.size(); ++i) {
            std::vector<BootRecord> hist;
            for (size_t j = i >= size_t(opt.prior_boots) ? i - size_t(opt.prior_boots) : 0; j < i; ++j)
                hist.push_back({labels[j], Vec3::Constant(1e-5), 0, false, 0, 0});
            priors[i] = prior_from_history(hist, po);
        }
    }

    // The mean's RMSE over a grid of T, for the equivalent averaging time.
    std::vector<double> grid;
    for (double t = 0.1; t <= std::min(60.0, shortest_s / 2) * 1.0001; t *= 1.25) grid.push_back(t);

    EvalResult out;
    out.recordings = recs.size();
    std::vector<double> scratch;
    for (const bool power_up : {false, true}) {
        const std::string proto = power_up ? "power-up" : "all";
        auto score = [&](const std::string& method, double t) {
            Scorer sc;
            for (size_t i = size_t(std::max(0, opt.min_prior_boots)); i < recs.size(); ++i) {
                const auto& g = recs[i].gyro_rad_s;
                const size_t win = size_t(std::llround(t * recs[i].rate_hz));
                for (size_t s : window_starts(g.size(), win, power_up))
                    sc.add(estimate(method, std::span<const Vec3>(g.data() + s, win), recs[i].rate_hz, priors[i],
                                    opt.cnn, scratch) -
                           labels[i]);
            }
            return sc;
        };
        std::vector<double> grid_rmse;
        for (double t : grid) grid_rmse.push_back(score("mean", t).rmse_mrad_s());
        auto equiv = [&](double rmse) -> std::optional<double> {
            // Walk the (noisy, mostly decreasing) curve for the first crossing; log-log interpolation.
            for (size_t k = 1; k < grid.size(); ++k) {
                const double a = grid_rmse[k - 1], b = grid_rmse[k];
                if ((a - rmse) * (b - rmse) <= 0 && a > 0 && b > 0 && a != b) {
                    const double f = std::log(rmse / a) / std::log(b / a);
                    return grid[k - 1] * std::pow(grid[k] / grid[k - 1], f);
                }
            }
            return std::nullopt;
        };
        for (double t : opt.windows_s) {
            const Scorer base = score("mean", t);
            for (const auto& m : opt.methods) {
                const Scorer sc = m == "mean" ? base : score(m, t);
                EvalCell cell;
                cell.windows = sc.n;
                cell.rmse_mrad_s = sc.rmse_mrad_s();
                cell.gamma_pct = base.rmse_mrad_s() > 0 ? cell.rmse_mrad_s / base.rmse_mrad_s() * 100 : 0;
                cell.equiv_s = m == "mean" ? std::optional<double>(t) : equiv(cell.rmse_mrad_s);
                if (sc.n > 0) out.protocols[proto][m][window_key(t)] = cell;
            }
        }
    }
    return out;
}

}  // namespace gyrod
