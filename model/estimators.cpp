#include "model/estimators.h"

#include <algorithm>
#include <cmath>

namespace gyrod {

namespace {
double median_of(std::vector<double>& v) {
    const size_t m = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + long(m), v.end());
    const double hi = v[m];
    if (v.size() % 2 == 1) return hi;
    return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + long(m)));
}

// Median and MAD-based robust sigma of one axis.
void robust_center(std::span<const Vec3> w, int axis, std::vector<double>& scratch, double& center, double& scale) {
    scratch.resize(w.size());
    for (size_t i = 0; i < w.size(); ++i) scratch[i] = w[i][axis];
    center = median_of(scratch);
    for (size_t i = 0; i < w.size(); ++i) scratch[i] = std::abs(w[i][axis] - center);
    scale = 1.4826 * median_of(scratch);
}
}  // namespace

WindowEstimate estimate_mean(std::span<const Vec3> w, double noise_sigma_rad_s) {
    WindowEstimate e;
    if (w.empty()) return e;
    const double n = double(w.size());
    Vec3 sum = Vec3::Zero();
    for (const Vec3& v : w) sum += v;
    e.bias_rad_s = sum / n;
    if (noise_sigma_rad_s > 0) {
        e.sigma_rad_s = Vec3::Constant(noise_sigma_rad_s / std::sqrt(n));
    } else if (w.size() > 1) {
        Vec3 ss = Vec3::Zero();
        for (const Vec3& v : w) ss += (v - e.bias_rad_s).cwiseAbs2();
        e.sigma_rad_s = (ss / (n - 1)).cwiseSqrt() / std::sqrt(n);
    }
    return e;
}

WindowEstimate estimate_median(std::span<const Vec3> w, std::vector<double>& scratch) {
    WindowEstimate e;
    if (w.empty()) return e;
    for (int a = 0; a < 3; ++a) {
        double c = 0, s = 0;
        robust_center(w, a, scratch, c, s);
        e.bias_rad_s[a] = c;
        e.sigma_rad_s[a] = 1.2533 * s / std::sqrt(double(w.size()));
    }
    return e;
}

WindowEstimate estimate_huber(std::span<const Vec3> w, std::vector<double>& scratch, double k) {
    WindowEstimate e;
    if (w.empty()) return e;
    for (int a = 0; a < 3; ++a) {
        double mu = 0, s = 0;
        robust_center(w, a, scratch, mu, s);
        if (s <= 0) {
            e.bias_rad_s[a] = mu;
            continue;
        }
        const double c = k * s;
        for (int iter = 0; iter < 30; ++iter) {
            double num = 0, den = 0;
            for (const Vec3& v : w) {
                const double r = v[a] - mu;
                const double wt = std::abs(r) <= c ? 1.0 : c / std::abs(r);
                num += wt * v[a];
                den += wt;
            }
            const double next = num / den;
            const bool done = std::abs(next - mu) < 1e-6 * s;
            mu = next;
            if (done) break;
        }
        e.bias_rad_s[a] = mu;
        e.sigma_rad_s[a] = 1.05 * s / std::sqrt(double(w.size()));  // 95 % Gaussian efficiency
    }
    return e;
}

// Newton's steps from the moments' 99 % point, where the share beyond is
// convex, approach the root from below.
double mixture_sigma_99(const double* w, const double* m, const double* v, int n, double center, double moments_var) {
    constexpr double kShare = 0.01, kZ = 2.5758, kInvSqrt2Pi = 0.3989422804014327;
    double q = kZ * std::sqrt(moments_var);
    for (int i = 0; i < 30; ++i) {
        double beyond = 0, slope = 0;
        for (int h = 0; h < n; ++h) {
            if (!(w[h] > 0) || !(v[h] > 0)) continue;
            const double s = std::sqrt(v[h]), d = m[h] - center, up = (q - d) / s, down = (q + d) / s;
            beyond += w[h] * 0.5 * (std::erfc(up / std::sqrt(2.0)) + std::erfc(down / std::sqrt(2.0)));
            slope += w[h] * kInvSqrt2Pi * (std::exp(-0.5 * up * up) + std::exp(-0.5 * down * down)) / s;
        }
        if (beyond <= kShare) return i == 0 ? 0 : q / kZ;
        if (!(slope > 0)) return q / kZ;
        const double step = (beyond - kShare) / slope;
        q += step;
        if (step < 1e-4 * q) return q / kZ;
    }
    return q / kZ;
}

}  // namespace gyrod
