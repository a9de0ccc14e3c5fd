#include "model/lab/allan.h"

#include <Eigen/Dense>
#include <cmath>

namespace gyrod {

std::vector<AllanPoint> allan_deviation(const std::vector<Vec3>& rates, double rate_hz, int points_per_decade) {
    std::vector<AllanPoint> out;
    const size_t n = rates.size();
    if (n < 8 || rate_hz <= 0) return out;
    const double dt = 1.0 / rate_hz;
    // Integrated angle; theta[0] = 0.
    std::vector<Vec3> theta(n + 1, Vec3::Zero());
    for (size_t i = 0; i < n; ++i) theta[i + 1] = theta[i] + rates[i] * dt;
    const size_t m_max = n / 10;
    size_t last_m = 0;
    for (int k = 0;; ++k) {
        const size_t m = size_t(std::llround(std::pow(10.0, double(k) / points_per_decade)));
        if (m > m_max) break;
        if (m == last_m) continue;
        last_m = m;
        const double tau = double(m) * dt;
        Vec3 acc = Vec3::Zero();
        const size_t terms = n + 1 - 2 * m;
        for (size_t i = 0; i < terms; ++i) {
            const Vec3 d = theta[i + 2 * m] - 2.0 * theta[i + m] + theta[i];
            acc += d.cwiseProduct(d);
        }
        const Vec3 avar = acc / (2.0 * tau * tau * double(terms));
        out.push_back({tau, avar.cwiseSqrt(), double(terms), double(n) / double(m)});
    }
    return out;
}

NoiseFit fit_noise_terms(const std::vector<AllanPoint>& adev) {
    NoiseFit fit;
    if (adev.size() < 4) return fit;
    constexpr double kFlicker = 0.664;
    for (int axis = 0; axis < 3; ++axis) {
        bool use[4] = {true, true, true, true};
        Eigen::Vector4d coef = Eigen::Vector4d::Zero();
        for (int iter = 0; iter < 4; ++iter) {
            Eigen::MatrixXd A(adev.size(), 4);
            Eigen::VectorXd b(adev.size());
            for (size_t i = 0; i < adev.size(); ++i) {
                const double tau = adev[i].tau_s;
                const double v = adev[i].adev_rad_s[axis] * adev[i].adev_rad_s[axis];
                // Weight by the inverse standard error of the Allan variance estimate:
                // relative error ~ sqrt(2 m / N), so long-tau points with few
                // independent clusters count for less.
                const double rel = std::sqrt(2.0 / std::max(1.0, adev[i].independent_clusters));
                const double w = v > 0 ? 1.0 / (v * rel) : 0.0;
                const double basis[4] = {3.0 / (tau * tau), 1.0 / tau, 1.0, tau / 3.0};
                for (int j = 0; j < 4; ++j) A(Eigen::Index(i), j) = use[j] ? basis[j] * w : 0.0;
                b(Eigen::Index(i)) = v * w;
            }
            coef = A.completeOrthogonalDecomposition().solve(b);
            bool changed = false;
            for (int j = 0; j < 4; ++j)
                if (use[j] && coef[j] < 0) {
                    use[j] = false;
                    changed = true;
                }
            if (!changed) break;
        }
        for (int j = 0; j < 4; ++j)
            if (!use[j] || coef[j] < 0) coef[j] = 0;
        fit.quantization_rad[axis] = std::sqrt(coef[0]);
        fit.arw_rad_s_sqrt_hz[axis] = std::sqrt(coef[1]);
        fit.bias_instability_rad_s[axis] = std::sqrt(coef[2]) / kFlicker;
        fit.rrw_rad_s_sqrt_s[axis] = std::sqrt(coef[3]);
    }
    return fit;
}

}  // namespace gyrod
