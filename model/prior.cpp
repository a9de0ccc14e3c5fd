#include "model/prior.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace gyrod {

namespace {
double median(std::vector<double> v) {
    const size_t m = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + long(m), v.end());
    double hi = v[m];
    if (v.size() % 2 == 1) return hi;
    const double lo = *std::max_element(v.begin(), v.begin() + long(m));
    return 0.5 * (lo + hi);
}

// How well one boot knew its own bias: the median of the records' variances.
double record_var(const std::vector<BootRecord>& history, int axis) {
    std::vector<double> v;
    for (const auto& h : history)
        if (std::isfinite(h.sigma_rad_s[axis])) v.push_back(h.sigma_rad_s[axis] * h.sigma_rad_s[axis]);
    return v.empty() ? 0.0 : median(v);
}

// The scatter of boot biases about their center: a sum of squares and the
// degrees of freedom it carries. Plain below robust_from_boots boots: with
// fewer, a robust spread is decided by the two that agree best (of three,
// one residual about the median is 0 and the MAD is the smaller of the
// other two), and a wild boot only widens a plain one. From there each
// residual is its own term of a mixture, a normal of the spread or, of
// wild_boot_probability, a wild boot's far wider one: one wild boot cannot
// decide the spread, and the others count in full. (The MAD used before
// held 37 % of their information: a tenth boot's prior had the tails of
// four boots, and its sigma was served 1.7x too wide at 1 s.)
struct Scatter {
    double sum_sq = 0;
    double dof = 0;
    std::vector<double> residuals;  // when each counts alone (mixture)
    bool mixture = false;
};
Scatter scatter_of(const std::vector<double>& residuals, int dof, const PriorOptions& o) {
    if (dof <= 0) return {};
    double ss = 0;
    for (double r : residuals) ss += r * r;
    const bool mixture = int(residuals.size()) >= o.robust_from_boots && o.wild_boot_probability > 0 &&
                         o.wild_boot_probability < 1 && o.wild_boot_sigmas * o.default_repeatability_rad_s > 0;
    return {ss, double(dof), mixture ? residuals : std::vector<double>{}, mixture};
}

// log((1 - e) N(r; 0, v) + e N(r; 0, v_wild)), either term as small as it may be.
double log_mixture_density(double r, double v, double e, double v_wild) {
    const double a = std::log1p(-e) - 0.5 * std::log(v) - 0.5 * r * r / v;
    const double b = std::log(e) - 0.5 * std::log(v_wild) - 0.5 * r * r / v_wild;
    const double hi = std::max(a, b);
    return hi + std::log(std::exp(a - hi) + std::exp(b - hi));
}

// The 68.27 % half-width of the next boot's bias about the center of n
// earlier boots, when the turn-on spread s has a log-normal prior of median
// exp(log_s_median) and width w (natural log units): given the scatter, the
// posterior of log s is evaluated on a grid, and the next boot's bias is the
// mixture of normals N(0, s^2 + (s^2 + record_var) / n) over it. Also that
// mixture as two normals for the calibrator, as a single normal of the
// half-width has tails too light for it: a core and, of tail_probability, a
// wider tail, placed so that the two keep the mixture's 68.27 % half-width
// and its tail_share one. A small tail probability keeps down what the tail
// costs where the data cannot yet tell it from the core.
struct Predictive {
    double half_width = 0;
    double core_var = 0, tail_var = 0, tail_probability = 0;
};

// The share within half-width h of a normal of sigma s.
double within(double h, double s) { return std::erf(h / (std::sqrt(2.0) * s)); }

// Given the tail's sigma, the core's that keeps the 68.27 % half-width h1.
double core_sigma_for(double h1, double tail_sigma, double q) {
    double lo = std::log(h1) - 12, hi = std::log(h1) + 12;
    for (int it = 0; it < 80; ++it) {
        const double mid = 0.5 * (lo + hi);
        ((1 - q) * within(h1, std::exp(mid)) + q * within(h1, tail_sigma) > 0.682689 ? lo : hi) = mid;
    }
    return std::exp(0.5 * (lo + hi));
}

// p's two normals, from the mixture's half-width h_tail for tail_share.
void split_in_two(Predictive& p, double h_tail, const PriorOptions& o) {
    const double h1 = p.half_width, q = o.tail_probability, share = o.tail_share;
    p.core_var = p.tail_var = h1 * h1;
    double normal = 1, step = 1;  // a unit normal's half-width for that share
    for (int it = 0; it < 60; ++it, step *= 0.5) normal += within(normal, 1) < share ? step : -step;
    if (!(q > 0 && q < 1 && h_tail > normal * h1 * (1 + 1e-6))) return;  // as light as a normal's: one normal
    // The tail's sigma from h1 up: the wider it is, the less of the share it keeps.
    double lo = std::log(h1), hi = std::log(h_tail) + 12;
    for (int it = 0; it < 80; ++it) {
        const double mid = 0.5 * (lo + hi), tail = std::exp(mid), core = core_sigma_for(h1, tail, q);
        ((1 - q) * within(h_tail, core) + q * within(h_tail, tail) > share ? lo : hi) = mid;
    }
    const double tail = std::exp(0.5 * (lo + hi)), core = core_sigma_for(h1, tail, q);
    p.core_var = core * core;
    p.tail_var = tail * tail;
    p.tail_probability = q;
}

Predictive mixture_predictive(double log_s_median, double w, const Scatter& scatter, int n, double record_var,
                              const PriorOptions& o) {
    // Residuals about the center are narrower than the draws by dof / n.
    const double shrink = scatter.dof / double(std::max<size_t>(1, scatter.residuals.size()));
    const double wild = o.wild_boot_sigmas * o.default_repeatability_rad_s;
    const double v_wild = wild * wild + record_var;
    constexpr int kGrid = 241;  // 1/20 of a sigma per step, over +-6 sigma of the prior
    const double lo = log_s_median - 6.0 * w, step = 12.0 * w / (kGrid - 1);
    std::array<double, kGrid> log_post{}, var{};
    double best = -std::numeric_limits<double>::infinity();
    for (size_t j = 0; j < kGrid; ++j) {
        const double u = lo + step * double(j), s2 = std::exp(2.0 * u), v = s2 + record_var;
        const double z = (u - log_s_median) / w;
        // Flat in s below the noise: the log-normal's density (in log s) times
        // s / sqrt(s^2 + noise), its own far above the noise. Not at one
        // boot, which has no scatter and keeps the assumed spread's prior.
        const double below_noise = o.spread_flat_below_noise && scatter.dof > 0 ? 0.5 * std::log(s2 / v) : 0.0;
        const double log_prior = -0.5 * z * z + below_noise;
        if (scatter.mixture) {
            log_post[j] = log_prior;
            for (double r : scatter.residuals)
                log_post[j] += log_mixture_density(r, v * shrink, o.wild_boot_probability, v_wild * shrink);
        } else {
            log_post[j] = log_prior - 0.5 * scatter.dof * std::log(v) - scatter.sum_sq / (2.0 * v);
        }
        var[j] = s2 + v / double(n);
        best = std::max(best, log_post[j]);
    }
    std::array<double, kGrid> weight{};
    double total = 0;
    for (size_t j = 0; j < kGrid; ++j) total += weight[j] = std::exp(log_post[j] - best);
    const auto coverage = [&](double q) {
        double c = 0;
        for (size_t j = 0; j < kGrid; ++j) c += weight[j] * std::erf(q / std::sqrt(2.0 * var[j]));
        return c / total;
    };
    // Not a structured binding: clang 14 (the fuzz build) cannot capture one.
    const double var_min = *std::min_element(var.begin(), var.end());
    const double var_max = *std::max_element(var.begin(), var.end());
    const auto half_width = [&](double share) {
        double log_lo = 0.5 * std::log(var_min) - 1.0, log_hi = 0.5 * std::log(var_max) + 1.0;
        for (int it = 0; it < 60; ++it) {
            const double mid = 0.5 * (log_lo + log_hi);
            (coverage(std::exp(mid)) < share ? log_lo : log_hi) = mid;
        }
        return std::exp(0.5 * (log_lo + log_hi));
    };
    Predictive out;
    out.half_width = half_width(0.682689);
    split_in_two(out, half_width(o.tail_share), o);
    return out;
}

// The sigma of the next boot's bias. The prior on the spread is placed so that
// one earlier boot, which says nothing of the spread, gives exactly
// repeatability * sqrt(2), as a known spread would: the configured
// repeatability keeps its meaning, and from the second boot on the scatter
// moves it.
Predictive next_boot(const Scatter& scatter, int n, double record_var, const PriorOptions& o) {
    const double s0 = o.default_repeatability_rad_s;
    const double w = o.repeatability_decades * std::log(10.0);
    if (!(w > 0)) {  // the spread taken as known: one normal
        const double var = s0 * s0 + (s0 * s0 + record_var) / double(n);
        return {std::sqrt(var), var, var, 0.0};
    }
    // Scale-free: the shift depends on w alone.
    const double shift = std::log(mixture_predictive(0.0, w, Scatter{}, 1, 0.0, o).half_width / std::sqrt(2.0));
    Predictive pred = mixture_predictive(std::log(s0) - shift, w, scatter, n, record_var, o);
    // One boot says nothing of the spread: its prior's tails are the assumed
    // spread's width, far wider than the half-width tells, and one normal of
    // that half-width covers the second boot as it is (99 % within 3 sigma).
    if (scatter.dof <= 0) pred.tail_probability = 0;
    return pred;
}

// The prior's axis a from the next boot's predictive.
void set_axis(BiasPrior& p, int a, const Predictive& pred) {
    p.sigma_rad_s[a] = pred.half_width;
    p.core_sigma_rad_s[a] = std::sqrt(pred.core_var);
    p.tail_sigma_rad_s[a] = std::sqrt(pred.tail_var);
    p.tail_probability[a] = pred.tail_probability;
}
}  // namespace

namespace {
void transient_from_history(const std::vector<BootRecord>& history, BiasPrior& p) {
    for (const auto& h : history) {
        const Vec3 var = h.transient_sigma_rad_s.cwiseAbs2();
        if (!h.has_transient || !h.transient_rad_s.allFinite() || !var.allFinite() || !(var.minCoeff() > 0)) continue;
        p.transients.push_back({h.transient_rad_s, var});
    }
    for (const auto& h : history)
        if (h.has_early_offset && std::isfinite(h.early_offset_log_bf))
            p.early_offset_log_bfs.push_back(h.early_offset_log_bf);
    for (const auto& h : history)
        if (h.settling.measured()) p.settling_profiles.push_back(h.settling);
}
}  // namespace

BiasPrior prior_from_history(const std::vector<BootRecord>& history, const PriorOptions& options, double now_unix_s) {
    BiasPrior p;
    if (history.empty()) return p;
    p.valid = true;
    const size_t n = history.size();

    std::vector<double> temps;
    for (const auto& h : history)
        if (h.has_temp) temps.push_back(h.temp_c);
    const bool slope_ok =
        int(temps.size()) >= options.min_boots_for_slope && temps.size() == n &&
        *std::max_element(temps.begin(), temps.end()) - *std::min_element(temps.begin(), temps.end()) >=
            options.min_temp_span_c;
    if (slope_ok) {
        p.has_temp_model = true;
        p.temp_ref_c = median(temps);
        double t_mean = 0, t_var = 0;
        for (double t : temps) t_mean += t / double(n);
        for (double t : temps) t_var += (t - t_mean) * (t - t_mean) / double(n);
        for (int a = 0; a < 3; ++a) {
            // Theil-Sen: the median of pairwise slopes, robust to a bad boot.
            std::vector<double> slopes;
            for (size_t i = 0; i < n; ++i)
                for (size_t j = i + 1; j < n; ++j) {
                    const double dt = history[j].temp_c - history[i].temp_c;
                    if (std::abs(dt) > 0.5)
                        slopes.push_back((history[j].bias_rad_s[a] - history[i].bias_rad_s[a]) / dt);
                }
            const double slope = slopes.empty() ? 0.0 : median(slopes);
            std::vector<double> at_ref, residuals;
            for (const auto& h : history) at_ref.push_back(h.bias_rad_s[a] - slope * (h.temp_c - p.temp_ref_c));
            const double center = median(at_ref);
            for (double v : at_ref) residuals.push_back(v - center);
            const int dof = int(n) - 2;  // the center and the slope
            p.bias_rad_s[a] = center;
            set_axis(p, a, next_boot(scatter_of(residuals, dof, options), int(n), record_var(history, a), options));
            const double spread = p.sigma_rad_s[a] / std::sqrt(1.0 + 1.0 / double(n));
            p.temp_slope_rad_s_per_c[a] = slope;
            p.temp_slope_sigma[a] = spread / std::sqrt(std::max(t_var, 1e-6) * double(n));
        }
    } else {
        for (int a = 0; a < 3; ++a) {
            std::vector<double> b;
            for (const auto& h : history) b.push_back(h.bias_rad_s[a]);
            const double center = median(b);
            std::vector<double> residuals;
            for (double x : b) residuals.push_back(x - center);
            const int dof = int(n) - 1;
            p.bias_rad_s[a] = center;
            set_axis(p, a, next_boot(scatter_of(residuals, dof, options), int(n), record_var(history, a), options));
        }
    }
    transient_from_history(history, p);
    // Time since the last boot widens the prior.
    const double last = history.back().unix_s;
    if (now_unix_s > 0 && last > 0 && now_unix_s > last) {
        const double days = (now_unix_s - last) / 86400.0;
        const double aging2 = options.aging_rad_s_sqrt_day * options.aging_rad_s_sqrt_day * days;
        for (Vec3* sigma : {&p.sigma_rad_s, &p.core_sigma_rad_s, &p.tail_sigma_rad_s})
            *sigma = (sigma->cwiseAbs2() + Vec3::Constant(aging2)).cwiseSqrt();
    }
    return p;
}

}  // namespace gyrod
