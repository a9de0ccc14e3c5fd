#include "model/lab/cnn_train.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <thread>

namespace gyrod {

bool add_training_window(const CnnArch& arch, std::span<const Vec3> window, double rate_hz, const Vec3& label,
                         std::vector<TrainSample>& out) {
    TrainSample s;
    const int L = int(double(window.size()) / rate_hz * arch.model_rate_hz + 1e-9);
    if (L < 1) return false;
    s.in.x.assign(size_t(3 * L), 0.0);
    std::vector<double> scratch;
    if (!cnn_prepare(arch, window, rate_hz, s.in, scratch)) return false;
    s.target = (label - s.in.mean).cwiseQuotient(s.in.sigma_mean);
    if (!s.target.allFinite()) return false;
    out.push_back(std::move(s));
    return true;
}

void add_disturbance(std::vector<Vec3>& w, double rate_hz, const DisturbanceOptions& o, Rng& rng) {
    const int kind = int(rng.uniform() * 3);
    Vec3 axis(rng.normal(), rng.normal(), rng.normal());
    axis.normalize();
    const double dur_s = double(w.size()) / rate_hz;
    if (kind == 0) {  // tap
        const double len_s = rng.uniform(0.02, 0.1), peak = rng.uniform(0.3, o.tap_peak_rad_s_max);
        const double t0 = rng.uniform(0, std::max(0.0, dur_s - len_s));
        for (size_t i = 0; i < w.size(); ++i) {
            const double t = double(i) / rate_hz - t0;
            if (t >= 0 && t < len_s) w[i] += peak * std::sin(kPi * t / len_s) * axis;
        }
    } else if (kind == 1) {  // bump: a knock that turns the platform to a new attitude
        const double len_s = rng.uniform(0.1, 0.4), rate = rng.uniform(0.02, o.bump_rate_rad_s_max);
        const double t0 = rng.uniform(0, std::max(0.0, dur_s - len_s));
        for (size_t i = 0; i < w.size(); ++i) {
            const double t = double(i) / rate_hz - t0;
            if (t >= 0 && t < len_s) w[i] += rate * axis;
        }
    } else {  // vibration
        const double f = rng.uniform(5, 30), amp = rng.uniform(0.005, o.vib_amp_rad_s_max), ph = rng.uniform(0, 2 * kPi);
        for (size_t i = 0; i < w.size(); ++i) w[i] += amp * std::sin(2 * kPi * f * double(i) / rate_hz + ph) * axis;
    }
}

void build_sim_dataset(const CnnArch& arch, const SimDataOptions& o, std::vector<TrainSample>& out) {
    Rng rng(o.seed);
    std::vector<Vec3> w;
    for (int k = 0; k < o.windows; ++k) {
        SimConfig c;
        c.seed = rng.next_u64() >> 2;
        c.boot = uint32_t(k);
        c.rate_hz = o.rates_hz[size_t(rng.uniform() * double(o.rates_hz.size()))];
        c.error.arw_rad_s_sqrt_hz = std::exp(rng.uniform(std::log(o.arw_min), std::log(o.arw_max)));
        c.error.bias_instability_rad_s = std::exp(rng.uniform(std::log(o.bi_min), std::log(o.bi_max)));
        c.error.flicker_terms = 8;
        c.with_accel = c.with_temp = false;
        const double T = o.windows_s[size_t(rng.uniform() * double(o.windows_s.size()))];
        GyroSimulator sim(c);
        w.assign(size_t(T * c.rate_hz), Vec3::Zero());
        Vec3 truth = Vec3::Zero();
        ImuSample s;
        SimTruth t;
        for (auto& g : w) {
            sim.next(s, t);
            g = s.gyro_rad_s;
            truth += t.bias_rad_s;
        }
        truth /= double(w.size());
        if (rng.uniform() < o.disturbance.probability) add_disturbance(w, c.rate_hz, o.disturbance, rng);
        add_training_window(arch, w, c.rate_hz, truth, out);
    }
}

void build_real_dataset(const CnnArch& arch, const std::vector<std::vector<Vec3>>& recs, double rate_hz,
                        const RealDataOptions& o, std::vector<TrainSample>& out) {
    Rng rng(o.seed);
    std::vector<Vec3> w;
    for (const auto& r : recs) {
        Vec3 label = Vec3::Zero();
        for (const auto& g : r) label += g;
        label /= double(r.size());
        for (double T : o.windows_s) {
            const size_t n = size_t(T * rate_hz);
            for (size_t start = 0; start + n <= r.size(); start += n) {
                for (int c = 0; c < o.copies; ++c) {
                    w.assign(r.begin() + long(start), r.begin() + long(start + n));
                    const Vec3 db(rng.normal(0, o.aug_bias_sigma_rad_s), rng.normal(0, o.aug_bias_sigma_rad_s),
                                  rng.normal(0, o.aug_bias_sigma_rad_s));
                    const double sn = c == 0 ? 0.0 : rng.uniform(0, o.aug_noise_max_rad_s);
                    for (auto& g : w) g += db + Vec3(rng.normal(0, sn), rng.normal(0, sn), rng.normal(0, sn));
                    if (rng.uniform() < o.disturbance.probability) add_disturbance(w, rate_hz, o.disturbance, rng);
                    add_training_window(arch, w, rate_hz, label + db, out);
                }
            }
        }
    }
}

double cnn_sample_loss(const CnnOutput& out, const Vec3& target, Vec3& dc, Vec3& dv) {
    double loss = 0;
    for (int a = 0; a < 3; ++a) {
        const double e = out.correction[a] - target[a];
        const double iv = std::exp(-out.log_var[a]);
        // Huber on the correction (delta = 2 sigma_mean): taps with huge targets
        // cannot drown the clean windows, where the mean is optimal.
        constexpr double kDelta = 2.0;
        const double ae = std::abs(e);
        loss += (ae <= kDelta ? e * e : 2 * kDelta * ae - kDelta * kDelta) + 0.5 * (e * e * iv + out.log_var[a]);
        dc[a] = ae <= kDelta ? 2 * e : 2 * kDelta * (e > 0 ? 1 : -1);  // the NLL's pull on the bias is held fixed
        dv[a] = 0.5 * (1.0 - e * e * iv);
    }
    return loss;
}

namespace {
void zero(CnnParams& g) {
    for (auto& [n, t] : g.tensors()) std::fill(t->begin(), t->end(), 0.0);
}

struct Eval {
    double loss = 0, se_cnn = 0, se_mean = 0;
};

Eval evaluate_set(const CnnParams& p, const std::vector<TrainSample>& data, const std::vector<size_t>& idx,
                  CnnWorkspace& ws) {
    Eval e;
    CnnOutput o;
    Vec3 dc, dv;
    for (size_t i : idx) {
        const TrainSample& s = data[i];
        cnn_forward(p, s.in, ws, o);
        e.loss += cnn_sample_loss(o, s.target, dc, dv);
        e.se_cnn += (o.correction - s.target).cwiseProduct(s.in.sigma_mean).squaredNorm();
        e.se_mean += s.target.cwiseProduct(s.in.sigma_mean).squaredNorm();
    }
    const double n = std::max<double>(1, double(idx.size()));
    e.loss /= n;
    e.se_cnn = std::sqrt(e.se_cnn / n) * 1e3;
    e.se_mean = std::sqrt(e.se_mean / n) * 1e3;
    return e;
}
}  // namespace

TrainReport train_cnn(CnnParams& params, std::vector<TrainSample>& data, const TrainOptions& o) {
    TrainReport rep;
    Rng rng(o.seed);
    std::vector<size_t> order(data.size());
    std::iota(order.begin(), order.end(), 0);
    for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[size_t(rng.uniform() * double(i))]);
    const size_t n_val = size_t(double(data.size()) * o.val_fraction);
    std::vector<size_t> val(order.begin(), order.begin() + long(n_val));
    std::vector<size_t> train(order.begin() + long(n_val), order.end());
    int max_len = 1;
    for (const auto& s : data) max_len = std::max(max_len, s.in.length);

    const int threads = std::max(1, o.threads);
    std::vector<CnnParams> grads(size_t(threads), params);
    std::vector<CnnWorkspace> wss(static_cast<size_t>(threads));
    for (auto& ws : wss) ws.reserve(params.arch, max_len);
    CnnParams m = params, v = params, best = params;
    zero(m);
    zero(v);
    auto pt = params.tensors();
    auto mt = m.tensors();
    auto vt = v.tensors();
    std::vector<decltype(pt)> gt;
    for (auto& g : grads) gt.push_back(g.tensors());
    double best_val = 1e300;
    int since_best = 0;
    long step = 0;
    for (int epoch = 0; epoch < o.epochs; ++epoch) {
        for (size_t i = train.size(); i > 1; --i) std::swap(train[i - 1], train[size_t(rng.uniform() * double(i))]);
        double train_loss = 0;
        for (size_t b0 = 0; b0 < train.size(); b0 += size_t(o.batch)) {
            const size_t b1 = std::min(train.size(), b0 + size_t(o.batch));
            std::vector<double> losses(size_t(threads), 0.0);
            auto work = [&](int t) {
                zero(grads[size_t(t)]);
                CnnOutput out;
                Vec3 dc, dv;
                for (size_t i = b0 + size_t(t); i < b1; i += size_t(threads)) {
                    const TrainSample& s = data[train[i]];
                    cnn_forward(params, s.in, wss[size_t(t)], out);
                    losses[size_t(t)] += cnn_sample_loss(out, s.target, dc, dv);
                    cnn_backward(params, s.in, wss[size_t(t)], dc, dv, grads[size_t(t)]);
                }
            };
            std::vector<std::thread> pool;
            for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
            work(0);
            for (auto& th : pool) th.join();
            for (double l : losses) train_loss += l;
            ++step;
            const double scale = 1.0 / double(b1 - b0);
            const double c1 = 1.0 - std::pow(o.beta1, double(step)), c2 = 1.0 - std::pow(o.beta2, double(step));
            for (size_t k = 0; k < pt.size(); ++k) {
                if (pt[k].first == "sigma_scale") continue;  // fitted after training
                std::vector<double>& P = *pt[k].second;
                for (size_t i = 0; i < P.size(); ++i) {
                    double g = 0;
                    for (int t = 0; t < threads; ++t) g += (*gt[size_t(t)][k].second)[i];  // fixed order
                    g *= scale;
                    double& mi = (*mt[k].second)[i];
                    double& vi = (*vt[k].second)[i];
                    mi = o.beta1 * mi + (1 - o.beta1) * g;
                    vi = o.beta2 * vi + (1 - o.beta2) * g * g;
                    P[i] -= o.lr * (mi / c1) / (std::sqrt(vi / c2) + o.eps);
                }
            }
        }
        const Eval ev = evaluate_set(params, data, val, wss[0]);
        rep.epochs_run = epoch + 1;
        if (o.on_epoch) o.on_epoch(epoch, train_loss / double(train.size()), ev.loss, ev.se_cnn);
        if (ev.loss < best_val - 1e-6) {
            best_val = ev.loss;
            best = params;
            since_best = 0;
        } else if (++since_best >= o.patience) {
            break;
        }
    }
    params = best;
    // Post-hoc sigma calibration on the validation split: the scale that puts
    // 68.3 % of errors within 1 sigma (the log-variance head alone runs wide).
    {
        std::vector<double> ratios;
        CnnOutput out;
        for (size_t i : val) {
            cnn_forward(params, data[i].in, wss[0], out);
            for (int a = 0; a < 3; ++a)
                ratios.push_back(std::abs(out.correction[a] - data[i].target[a]) / std::exp(0.5 * out.log_var[a]));
        }
        if (!ratios.empty()) {
            const size_t q = size_t(0.683 * double(ratios.size()));
            std::nth_element(ratios.begin(), ratios.begin() + long(q), ratios.end());
            params.sigma_scale[0] = std::clamp(ratios[q], 0.1, 10.0);
        }
    }
    const Eval ev = evaluate_set(params, data, val, wss[0]);
    rep.best_val_loss = ev.loss;
    rep.val_rmse_mrad_s = ev.se_cnn;
    rep.val_mean_rmse_mrad_s = ev.se_mean;
    return rep;
}

}  // namespace gyrod
