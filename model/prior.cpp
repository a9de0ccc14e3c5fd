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
}  // namespace

BiasPrior prior_from_history(const std::vector<BootRecord>& history, const PriorOptions& options) {
    BiasPrior p;
    if (history.empty()) return p;
    p.valid = true;
    const size_t n = history.size();
    for (int a = 0; a < 3; ++a) {
        std::vector<double> b, s;
        for (const auto& h : history) {
            b.push_back(h.bias_rad_s[a]);
            s.push_back(h.sigma_rad_s[a]);
        }
        const double center = median(b);
        double spread = options.default_repeatability_rad_s;
        if (int(n) >= options.min_boots_for_spread) {
            std::vector<double> dev;
            for (double x : b) dev.push_back(std::abs(x - center));
            // MAD -> sigma, with a small-sample inflation so few boots are not overconfident.
            spread = 1.4826 * median(dev) * std::sqrt(1.0 + 2.0 / double(n));
            spread = std::max(spread, median(s));
        }
        // The next boot's bias is a new draw: its uncertainty is the spread plus
        // the uncertainty of the center (spread / sqrt(n)).
        p.bias_rad_s[a] = center;
        p.sigma_rad_s[a] = spread * std::sqrt(1.0 + 1.0 / double(n));
    }
    return p;
}

}  // namespace gyrod
