#include "model/lab/evaluation.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <set>
#include <span>
#include <utility>

#include "model/calibrator.h"
#include "model/estimators.h"
#include "model/lab/allan.h"
#include "model/prior.h"

namespace gyrod {

std::string window_key(double t) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", t);
    return buf;
}

const EvalMethod* find_eval_method(std::string_view name) {
    for (const EvalMethod& m : kEvalMethods)
        if (m.name == name) return &m;
    return nullptr;
}

std::string eval_method_names() {
    std::string out;
    for (const EvalMethod& m : kEvalMethods) out += (out.empty() ? "" : ", ") + std::string(m.name);
    return out;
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
    // The served sigma's coverage of one recording's axis, or of several.
    struct Coverage {
        size_t axes = 0, within1 = 0, within3 = 0;
        double share1() const { return double(within1) / double(axes); }
        double share3() const { return double(within3) / double(axes); }
    };
    std::map<std::pair<size_t, int>, Coverage> by_axis;  // (recording, axis) -> its coverage
    void add_coverage(const Vec3& err, const Vec3& sigma, size_t recording) {
        for (int a = 0; a < 3; ++a) {
            Coverage& c = by_axis[{recording, a}];
            ++c.axes;
            c.within1 += std::abs(err[a]) <= sigma[a];
            c.within3 += std::abs(err[a]) <= 3 * sigma[a];
        }
    }
    Coverage coverage() const {
        Coverage all;
        for (const auto& [key, c] : by_axis) {
            all.axes += c.axes;
            all.within1 += c.within1;
            all.within3 += c.within3;
        }
        return all;
    }
    // The axis covered worst (fewest within 3 sigma, then within 1; the
    // first of equals), and the shares of the others.
    void fill_worst_axis(EvalCell& cell) const {
        if (by_axis.size() < 2) return;
        const auto worst = std::min_element(by_axis.begin(), by_axis.end(), [](const auto& a, const auto& b) {
            return std::pair(a.second.share3(), a.second.share1()) < std::pair(b.second.share3(), b.second.share1());
        });
        const Coverage& w = worst->second;
        const Coverage all = coverage();
        const Coverage others{all.axes - w.axes, all.within1 - w.within1, all.within3 - w.within3};
        cell.worst_axis = EvalCell::AxisCoverage{worst->first.first, worst->first.second, w.share1(), w.share3()};
        cell.others_within_1sigma = others.share1();
        cell.others_within_3sigma = others.share3();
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

// gyrod's Calibrator on a span of samples, started at its first as at a
// power-up, with the boot's prior (and the CNN, for fused). After each
// sample, `done(sample index, estimate)` may end the run early.
template <class Done>
BiasEstimate run_calibrator(std::span<const Vec3> w, double rate_hz, const BiasPrior& prior, CnnModel* cnn,
                            const CalibratorOptions& options, Done done) {
    Calibrator cal(options, rate_hz, prior, cnn);
    ImuSample s;
    const double period_ns = 1e9 / rate_hz;
    for (size_t i = 0; i < w.size(); ++i) {
        s.t_ns = int64_t(std::llround(double(i) * period_ns));
        s.gyro_rad_s = w[i];
        cal.update(s);
        if (done(i, cal.estimate())) break;
    }
    return cal.estimate();
}

// What gyrod serves at the window's end.
BiasEstimate served(std::span<const Vec3> w, double rate_hz, const BiasPrior& prior, CnnModel* cnn,
                    const CalibratorOptions& options) {
    return run_calibrator(w, rate_hz, prior, cnn, options, [](size_t, const BiasEstimate&) { return false; });
}

// The Calibrator's options for one recording: the evaluation's, with the
// device's own B and K when the recording knows them.
CalibratorOptions calibrator_for(const EvalRecording& r, const EvalOptions& opt) {
    CalibratorOptions c = opt.calibrator;
    if (r.bias_instability_rad_s > 0) c.bias_instability_rad_s = r.bias_instability_rad_s;
    if (r.rrw_rad_s_sqrt_s > 0) c.rrw_rad_s_sqrt_s = r.rrw_rad_s_sqrt_s;
    return c;
}

// Estimate from one window of recording `r` with one method. `prior` is used
// by kalman and fused only; they also give the sigma served (into `sigma`,
// when asked).
Vec3 estimate(const std::string& method, const EvalRecording& r, std::span<const Vec3> w, const BiasPrior& prior,
              const EvalOptions& opt, std::vector<double>& scratch, Vec3* sigma = nullptr) {
    const double rate_hz = r.rate_hz;
    if (method == "median") return estimate_median(w, scratch).bias_rad_s;
    if (method == "huber") return estimate_huber(w, scratch).bias_rad_s;
    if (method == "kalman" || method == "fused") {
        const BiasEstimate e = served(w, rate_hz, prior, method == "fused" ? opt.cnn : nullptr, calibrator_for(r, opt));
        if (sigma) *sigma = e.sigma_rad_s;
        return e.bias_rad_s;
    }
    WindowEstimate m = estimate_mean(w), c;
    if (method == "cnn" && opt.cnn && opt.cnn->estimate(w, rate_hz, c)) return c.bias_rad_s;
    return m.bias_rad_s;  // the mean, and a window the CNN cannot take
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
    for (const auto& m : opt.methods) {
        const EvalMethod* known = find_eval_method(m);
        if (!known) return make_error(EINVAL, "unknown method '" + m + "' (" + eval_method_names() + ")");
        if (known->needs_cnn && !opt.cnn) return make_error(EINVAL, "method '" + m + "' needs a weight file");
    }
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

// Priors per recording from up to prior_boots earlier ones, as gyrod keeps
// them: each boot's label as its bias, and the power-on transient that its
// calibrator saw in the boot's first seconds, with the prior it had then.
std::vector<BiasPrior> priors_of(const std::vector<EvalRecording>& recs, const std::vector<Vec3>& labels,
                                 const EvalOptions& opt) {
    constexpr double kTransientSeenS = 10;  // long after any settling
    std::vector<BiasPrior> priors(labels.size());
    if (opt.prior_boots <= 0) return priors;
    PriorOptions po;
    po.default_repeatability_rad_s = opt.default_repeatability_rad_s;
    std::vector<BootRecord> boots;
    for (size_t i = 0; i < labels.size(); ++i) {
        const size_t from = i >= size_t(opt.prior_boots) ? i - size_t(opt.prior_boots) : 0;
        priors[i] = prior_from_history({boots.begin() + long(from), boots.end()}, po);
        const EvalRecording& r = recs[i];
        const size_t n = std::min(r.gyro_rad_s.size(), size_t(kTransientSeenS * r.rate_hz));
        const BiasEstimate e = served(std::span<const Vec3>(r.gyro_rad_s.data(), n), r.rate_hz, priors[i], nullptr,
                                      calibrator_for(r, opt));
        BootRecord b{labels[i], Vec3::Constant(1e-5), 0, false, 0, 0};
        b.has_transient = e.transient_modelled;
        b.transient_rad_s = e.transient_rad_s;
        b.transient_sigma_rad_s = e.transient_sigma_rad_s;
        b.has_early_offset = e.early_offset_measured;
        b.early_offset_log_bf = e.early_offset_log_bf;
        b.settling = e.settling;
        boots.push_back(b);
    }
    return priors;
}

// What is scored: one recording, or the members of an array (aligned, same
// rate and length) whose estimates combine with weights summing to 1.
struct EvalUnit {
    std::vector<size_t> members;
    std::vector<double> weights;
};

std::vector<EvalUnit> single_units(size_t n) {
    std::vector<EvalUnit> units;
    for (size_t i = 0; i < n; ++i) units.push_back({{i}, {1.0}});
    return units;
}

// Scores every method and T for one protocol (all windows, or the power-up one).
class ProtocolScorer {
public:
    ProtocolScorer(const std::vector<EvalRecording>& recs, const std::vector<EvalUnit>& units,
                   const std::vector<Vec3>& labels, const std::vector<BiasPrior>& priors, const EvalOptions& opt,
                   bool power_up)
        : recs_(recs), units_(units), labels_(labels), priors_(priors), opt_(opt), power_up_(power_up) {
        for (const auto& r : recs) prefix_.push_back(prefix_sums(r.gyro_rad_s));
        double shortest_s = 1e300;
        for (const auto& r : recs) shortest_s = std::min(shortest_s, double(r.gyro_rad_s.size()) / r.rate_hz);
        // The mean's RMSE over a grid of T, for the equivalent averaging time.
        for (double t = 0.1; t <= std::min(60.0, shortest_s / 2) * 1.0001; t *= 1.25) grid_.push_back(t);
        for (double t : grid_) grid_rmse_.push_back(score("mean", t).rmse_mrad_s());
    }

    void fill(std::map<std::string, std::map<std::string, EvalCell>>& table) {
        for (double t : opt_.windows_s) {
            find_windows_without_still(t);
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
                if (const Scorer::Coverage all = sc.coverage(); all.axes > 0) {
                    cell.within_1sigma = all.share1();
                    cell.within_3sigma = all.share3();
                    sc.fill_worst_axis(cell);
                }
                cell.windows_without_still = without_still_.size();
                if (sc.n > 0) table[m][window_key(t)] = cell;
            }
        }
    }

private:
    // The windows (unit, start) at T whose Calibrator, as kalman and fused
    // run it, was still waiting for still data at the window's end; none
    // unless one of them is scored. What kalman serves on each is kept, so
    // its score does not run the Calibrator again.
    void find_windows_without_still(double t) {
        without_still_.clear();
        kalman_served_.clear();
        const auto& m = opt_.methods;
        if (std::find(m.begin(), m.end(), "kalman") == m.end() && std::find(m.begin(), m.end(), "fused") == m.end())
            return;
        for (size_t u = size_t(std::max(0, opt_.min_prior_boots)); u < units_.size(); ++u) {
            const EvalRecording& first = recs_[units_[u].members[0]];
            const size_t win = size_t(std::llround(t * first.rate_hz));
            for (size_t s : window_starts(first.gyro_rad_s.size(), win, power_up_))
                for (size_t i : units_[u].members) {
                    const auto& g = recs_[i].gyro_rad_s;
                    const BiasEstimate e = served(std::span<const Vec3>(g.data() + s, win), recs_[i].rate_hz,
                                                  priors_[i], nullptr, calibrator_for(recs_[i], opt_));
                    kalman_served_[{i, s}] = e;
                    if (e.state == CalState::Prior || e.state == CalState::WaitingStill) {
                        without_still_.insert({u, s});
                        break;
                    }
                }
        }
    }

    Scorer score(const std::string& method, double t) {
        Scorer sc;
        for (size_t u = size_t(std::max(0, opt_.min_prior_boots)); u < units_.size(); ++u) {
            const EvalUnit& unit = units_[u];
            const EvalRecording& first = recs_[unit.members[0]];  // members share rate and length
            const size_t len = first.gyro_rad_s.size();
            const size_t win = size_t(std::llround(t * first.rate_hz));
            const size_t horizon = size_t(std::llround(opt_.drift_horizon_s * first.rate_hz));
            for (size_t s : window_starts(len, win, power_up_)) {
                if (without_still_.count({u, s})) continue;
                // The unit's bias: its members' estimates, weighted; its truth likewise.
                Vec3 bias = Vec3::Zero(), label = Vec3::Zero(), sum = Vec3::Zero(), sigma = Vec3::Zero();
                const bool single = unit.members.size() == 1;
                const bool drift = horizon > 0 && s + win + horizon <= len;
                for (size_t k = 0; k < unit.members.size(); ++k) {
                    const size_t i = unit.members[k];
                    const auto& g = recs_[i].gyro_rad_s;
                    if (const auto kept = kalman_served_.find({i, s});
                        method == "kalman" && kept != kalman_served_.end()) {
                        bias += unit.weights[k] * kept->second.bias_rad_s;
                        if (single) sigma = kept->second.sigma_rad_s;
                    } else {
                        bias += unit.weights[k] * estimate(method, recs_[i], std::span<const Vec3>(g.data() + s, win),
                                                           priors_[i], opt_, scratch_, single ? &sigma : nullptr);
                    }
                    label += unit.weights[k] * labels_[i];
                    if (drift) sum += unit.weights[k] * (prefix_[i][s + win + horizon] - prefix_[i][s + win]);
                }
                sc.add(bias - label);
                if (single && (method == "kalman" || method == "fused"))
                    sc.add_coverage(bias - label, sigma, unit.members[0]);
                // The corrected rate integrated over the horizon after the window.
                if (drift) sc.add_drift((sum - double(horizon) * bias) / first.rate_hz);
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
    const std::vector<EvalUnit>& units_;
    const std::vector<Vec3>& labels_;
    const std::vector<BiasPrior>& priors_;
    const EvalOptions& opt_;
    bool power_up_;
    std::vector<std::vector<Vec3>> prefix_;
    std::vector<double> grid_, grid_rmse_, scratch_;
    std::set<std::pair<size_t, size_t>> without_still_;                // (unit, window start) at the T being filled
    std::map<std::pair<size_t, size_t>, BiasEstimate> kalman_served_;  // (recording, window start) at that T
};
}  // namespace

namespace {
// Each scored boot's Calibrator from power-up until it says calibrated.
std::map<std::string, CalibratedTime> times_to_calibrated(const std::vector<EvalRecording>& recs,
                                                          const std::vector<BiasPrior>& priors,
                                                          const EvalOptions& opt) {
    std::map<std::string, CalibratedTime> out;
    for (const std::string& m : opt.methods) {
        if (m != "kalman" && m != "fused") continue;
        CalibratedTime& ct = out[m];
        double sum = 0;
        for (size_t i = size_t(std::max(0, opt.min_prior_boots)); i < recs.size(); ++i) {
            const EvalRecording& r = recs[i];
            ++ct.boots;
            const size_t n = std::min(r.gyro_rad_s.size(), size_t(opt.calibrated_within_s * r.rate_hz));
            run_calibrator(std::span<const Vec3>(r.gyro_rad_s.data(), n), r.rate_hz, priors[i],
                           m == "fused" ? opt.cnn : nullptr, calibrator_for(r, opt),
                           [&](size_t k, const BiasEstimate& e) {
                               if (!is_calibrated(e.state)) return false;
                               const double t = double(k) / r.rate_hz;
                               sum += t;
                               ct.max_s = std::max(ct.max_s, t);
                               ++ct.calibrated;
                               return true;
                           });
        }
        ct.mean_s = ct.calibrated ? sum / double(ct.calibrated) : 0;
    }
    return out;
}
}  // namespace

Result<EvalResult> evaluate(const std::vector<EvalRecording>& recs, const EvalOptions& opt) {
    if (auto st = validate(recs, opt); !st.ok()) return st.error();
    const std::vector<Vec3> labels = labels_of(recs, opt);
    const std::vector<BiasPrior> priors = priors_of(recs, labels, opt);
    const std::vector<EvalUnit> units = single_units(recs.size());
    EvalResult out;
    out.recordings = recs.size();
    for (const bool power_up : {false, true})
        ProtocolScorer(recs, units, labels, priors, opt, power_up).fill(out.protocols[power_up ? "power-up" : "all"]);
    out.time_to_calibrated = times_to_calibrated(recs, priors, opt);
    return out;
}

namespace {
// One member onto the common grid: block means of `factor` samples (a member
// at the grid's rate keeps its samples). No sample is used twice.
EvalRecording block_average(const EvalRecording& r, double grid_hz, size_t grid_len) {
    EvalRecording out;
    out.rate_hz = grid_hz;
    out.label_rad_s = r.label_rad_s;
    const double step = r.rate_hz / grid_hz;  // >= 1
    for (size_t k = 0; k < grid_len; ++k) {
        const size_t a = size_t(std::floor(double(k) * step));
        const size_t b = std::min(r.gyro_rad_s.size(), size_t(std::floor(double(k + 1) * step)));
        Vec3 sum = Vec3::Zero();
        for (size_t i = a; i < b; ++i) sum += r.gyro_rad_s[i];
        out.gyro_rad_s.push_back(sum / double(std::max<size_t>(1, b - a)));
    }
    return out;
}

// A member's white-noise variance (rad/s)^2, mean of the axes: half the
// variance of successive differences, which a slowly moving bias leaves alone.
double white_noise_variance(const std::vector<Vec3>& g) {
    Vec3 sum = Vec3::Zero(), sum_sq = Vec3::Zero();
    for (size_t i = 1; i < g.size(); ++i) {
        const Vec3 d = g[i] - g[i - 1];
        sum += d;
        sum_sq += d.cwiseProduct(d);
    }
    const double n = double(g.size() - 1);
    const Vec3 var = (sum_sq - sum.cwiseProduct(sum) / n) / (n - 1);
    return var.mean() / 2;
}
}  // namespace

Result<ArrayAlignment> align_array(const std::vector<EvalRecording>& members) {
    if (members.size() < 2) return make_error(EINVAL, "an array needs at least two members");
    double grid_hz = 1e300;
    for (const auto& m : members) {
        if (m.rate_hz <= 0 || m.gyro_rad_s.size() < 2) return make_error(EINVAL, "an array member is empty");
        grid_hz = std::min(grid_hz, m.rate_hz);
    }
    size_t grid_len = SIZE_MAX;  // the shortest member, in grid samples
    for (const auto& m : members)
        grid_len = std::min(grid_len, size_t(std::floor(double(m.gyro_rad_s.size()) * grid_hz / m.rate_hz + 1e-9)));
    ArrayAlignment out;
    out.rate_hz = grid_hz;
    double inv_sum = 0;
    for (const auto& m : members) {
        out.members.push_back(block_average(m, grid_hz, grid_len));
        const double var = white_noise_variance(out.members.back().gyro_rad_s);
        if (!(var > 0)) return make_error(EINVAL, "an array member has no noise (a constant or stuck signal)");
        out.weights.push_back(1.0 / var);
        inv_sum += 1.0 / var;
    }
    for (double& w : out.weights) w /= inv_sum;  // inverse-variance weights summing to 1
    return out;
}

Result<EvalResult> evaluate_array(const ArrayAlignment& array, const EvalOptions& opt) {
    if (auto st = validate(array.members, opt); !st.ok()) return st.error();
    if (opt.prior_boots > 0) return make_error(EINVAL, "an array is one boot: --prior-boots does not apply");
    const std::vector<Vec3> labels = labels_of(array.members, opt);
    const std::vector<BiasPrior> priors(array.members.size());
    std::vector<EvalUnit> units(1);
    for (size_t i = 0; i < array.members.size(); ++i) units[0].members.push_back(i);
    units[0].weights = array.weights;
    EvalResult out;
    out.recordings = 1;
    for (const bool power_up : {false, true})
        ProtocolScorer(array.members, units, labels, priors, opt, power_up)
            .fill(out.protocols[power_up ? "power-up" : "all"]);
    return out;
}

std::vector<double> bias_instability_from_the_others(const std::vector<EvalRecording>& recordings) {
    std::vector<Vec3> fitted;
    for (const EvalRecording& r : recordings)
        fitted.push_back(fit_noise_terms(allan_deviation(r.gyro_rad_s, r.rate_hz)).bias_instability_rad_s);
    std::vector<double> out;
    for (size_t i = 0; i < recordings.size(); ++i) {
        std::vector<double> others;
        for (size_t j = 0; j < fitted.size(); ++j)
            for (int axis = 0; axis < 3; ++axis)
                if (j != i && fitted[j][axis] > 0) others.push_back(fitted[j][axis]);
        if (others.empty()) {
            out.push_back(0);
            continue;
        }
        std::sort(others.begin(), others.end());
        const size_t n = others.size();
        out.push_back(n % 2 ? others[n / 2] : 0.5 * (others[n / 2 - 1] + others[n / 2]));
    }
    return out;
}

}  // namespace gyrod
