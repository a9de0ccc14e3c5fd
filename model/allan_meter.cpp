#include "model/allan_meter.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace gyrod {

namespace {
constexpr double kFlicker = 0.664;  // the flicker floor of the Allan deviation, in B
constexpr double kClusterS = 1.0;   // the smallest tau (s)
}  // namespace

bool AllanSums::empty() const {
    return std::all_of(terms.begin(), terms.end(), [](double t) { return t == 0; });
}

bool AllanSums::plausible() const {
    for (int j = 0; j < kAllanLevels; ++j) {
        const Vec3& axes = axis_sum_rad2_s2[size_t(j)];
        if (!(std::isfinite(sum_rad2_s2[size_t(j)]) && sum_rad2_s2[size_t(j)] >= 0 && std::isfinite(terms[size_t(j)]) &&
              terms[size_t(j)] >= 0 && (terms[size_t(j)] > 0 || sum_rad2_s2[size_t(j)] == 0) && axes.allFinite() &&
              axes.minCoeff() >= 0 && (terms[size_t(j)] > 0 || axes.maxCoeff() == 0)))
            return false;
    }
    return true;
}

void AllanSums::axes_from_pooled() {
    for (int j = 0; j < kAllanLevels; ++j) axis_sum_rad2_s2[size_t(j)] = Vec3::Constant(sum_rad2_s2[size_t(j)]);
}

StillAllanMeter::StillAllanMeter(double rate_hz, const AllanSums& history, double max_terms_per_level)
    : per_cluster_(std::max(1, int(std::lround(kClusterS * rate_hz)))),
      max_terms_(max_terms_per_level),
      means_(size_t(2) << (kAllanLevels - 1), Vec3::Zero()) {
    if (history.plausible()) sums_ = history;
    for (int j = 0; j < kAllanLevels; ++j) {
        double& terms = sums_.terms[size_t(j)];
        if (terms > max_terms_) {
            sums_.sum_rad2_s2[size_t(j)] *= max_terms_ / terms;
            sums_.axis_sum_rad2_s2[size_t(j)] *= max_terms_ / terms;
            terms = max_terms_;
        }
    }
}

bool StillAllanMeter::add(const Vec3& gyro_rad_s, bool still) {
    if (!still || !gyro_rad_s.allFinite()) {
        cluster_sum_.setZero();
        cluster_n_ = 0;
        stretch_ = 0;
        return false;
    }
    cluster_sum_ += gyro_rad_s;
    if (++cluster_n_ < per_cluster_) return false;
    end_cluster();
    return stretch_ >= 2;
}

void StillAllanMeter::end_cluster() {
    const size_t cap = means_.size();
    means_[head_] = cluster_sum_ / double(cluster_n_);
    head_ = (head_ + 1) % cap;
    ++stretch_;
    cluster_sum_.setZero();
    cluster_n_ = 0;
    // Each level whose two adjacent clusters now end here adds a term.
    for (int j = 0; j < kAllanLevels; ++j) {
        const size_t m = size_t(1) << j;
        if (stretch_ < 2 * m) break;
        Vec3 newer = Vec3::Zero(), older = Vec3::Zero();
        for (size_t k = 0; k < m; ++k) {
            newer += means_[(head_ + cap - 1 - k) % cap];
            older += means_[(head_ + cap - 1 - m - k) % cap];
        }
        const Vec3 d = (newer - older) / double(m);
        double& terms = sums_.terms[size_t(j)];
        double& sum = sums_.sum_rad2_s2[size_t(j)];
        Vec3& axis_sum = sums_.axis_sum_rad2_s2[size_t(j)];
        if (terms >= max_terms_) {  // fade: the oldest terms count for less
            sum *= (max_terms_ - 1) / terms;
            axis_sum *= (max_terms_ - 1) / terms;
            terms = max_terms_ - 1;
        }
        sum += 0.5 * d.squaredNorm() / 3.0;
        axis_sum += 0.5 * d.cwiseProduct(d);
        terms += 1;
    }
}

namespace {
struct LevelFit {
    bool ok = false;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();  // N^2, (0.664 B)^2, K^2 / 3
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
};

// Weighted least squares of avar = N^2 / tau + (0.664 B)^2 + K^2 tau / 3
// over the levels of the pooled sums (axis < 0) or of one axis, each level
// weighed by its variance (2 avar^2 over its independent clusters).
LevelFit fit_levels(const AllanSums& sums, int axis, bool with_k) {
    LevelFit f;
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    int levels = 0;
    for (int j = 0; j < kAllanLevels; ++j) {
        const double terms = sums.terms[size_t(j)];
        if (terms < 1) continue;
        const double tau = kClusterS * double(1 << j);
        const double sum = axis < 0 ? sums.sum_rad2_s2[size_t(j)] : sums.axis_sum_rad2_s2[size_t(j)][axis];
        const double avar = sum / terms;
        if (!(avar > 0)) continue;
        const double independent = std::max(1.0, terms / double(1 << j)) * (axis < 0 ? 3.0 : 1.0);
        const double w = independent / (2.0 * avar * avar);
        const Eigen::Vector3d basis(1.0 / tau, 1.0, with_k ? tau : 0.0);
        A += w * basis * basis.transpose();
        b += w * avar * basis;
        ++levels;
    }
    if (levels < (with_k ? 4 : 3)) return f;
    if (!with_k) A(2, 2) = 1;
    f.cov = A.inverse();
    f.c = f.cov * b;
    f.ok = f.c.allFinite() && f.cov.allFinite();
    return f;
}
}  // namespace

AllanFit StillAllanMeter::fit(double max_relative_error) const {
    AllanFit out;
    for (int a = 0; a < 3; ++a)
        if (const LevelFit f = fit_levels(sums_, a, true); f.ok) {
            out.axis_rrw2_rad2_s3[a] = 3.0 * f.c[2];
            out.axis_rrw2_sigma_rad2_s3[a] = 3.0 * std::sqrt(std::max(0.0, f.cov(2, 2)));
        }
    // Pooled: K dropped when it comes out negative.
    for (const bool with_k : {true, false}) {
        const LevelFit f = fit_levels(sums_, -1, with_k);
        if (!f.ok) return out;
        if (with_k && f.c[2] < 0) continue;
        if (!(f.c[1] > 0)) return out;
        out.bias_instability_rad_s = std::sqrt(f.c[1]) / kFlicker;
        out.relative_error = std::sqrt(std::max(0.0, f.cov(1, 1))) / f.c[1];
        out.valid = out.relative_error <= max_relative_error;
        if (with_k && f.c[2] > 0) {
            out.rrw_rad_s_sqrt_s = std::sqrt(3.0 * f.c[2]);
            out.rrw_relative_error = std::sqrt(std::max(0.0, f.cov(2, 2))) / f.c[2];
        }
        return out;
    }
    return out;
}

}  // namespace gyrod
