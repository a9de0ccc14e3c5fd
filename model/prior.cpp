#include "model/prior.h"

#include <algorithm>
#include <cmath>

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

// Robust spread of residuals, inflated for small samples so few boots are not overconfident.
double robust_spread(const std::vector<double>& residuals) {
    std::vector<double> dev;
    for (double r : residuals) dev.push_back(std::abs(r));
    return 1.4826 * median(dev) * std::sqrt(1.0 + 2.0 / double(residuals.size()));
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
            double spread =
                int(n) >= options.min_boots_for_spread ? robust_spread(residuals) : options.default_repeatability_rad_s;
            p.bias_rad_s[a] = center;
            p.sigma_rad_s[a] = spread * std::sqrt(1.0 + 1.0 / double(n));
            p.temp_slope_rad_s_per_c[a] = slope;
            p.temp_slope_sigma[a] = spread / std::sqrt(std::max(t_var, 1e-6) * double(n));
        }
    } else {
        for (int a = 0; a < 3; ++a) {
            std::vector<double> b, s;
            for (const auto& h : history) {
                b.push_back(h.bias_rad_s[a]);
                s.push_back(h.sigma_rad_s[a]);
            }
            const double center = median(b);
            double spread = options.default_repeatability_rad_s;
            if (int(n) >= options.min_boots_for_spread) {
                std::vector<double> residuals;
                for (double x : b) residuals.push_back(x - center);
                spread = std::max(robust_spread(residuals), median(s));
            }
            // The next boot is a new draw: its uncertainty is the spread plus that of the center.
            p.bias_rad_s[a] = center;
            p.sigma_rad_s[a] = spread * std::sqrt(1.0 + 1.0 / double(n));
        }
    }
    // Time since the last boot widens the prior.
    const double last = history.back().unix_s;
    if (now_unix_s > 0 && last > 0 && now_unix_s > last) {
        const double days = (now_unix_s - last) / 86400.0;
        const double aging2 = options.aging_rad_s_sqrt_day * options.aging_rad_s_sqrt_day * days;
        p.sigma_rad_s = (p.sigma_rad_s.cwiseAbs2() + Vec3::Constant(aging2)).cwiseSqrt();
    }
    return p;
}

}  // namespace gyrod
