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
        const double f = rng.uniform(5, 30), amp = rng.uniform(0.005, o.vib_amp_rad_s_max),
                     ph = rng.uniform(0, 2 * kPi);
        for (size_t i = 0; i < w.size(); ++i) w[i] += amp * std::sin(2 * kPi * f * double(i) / rate_hz + ph) * axis;
    }
}

void build_sim_dataset(const CnnArch& arch, const SimDataOptions& o, std::vector<TrainSample>& out) {
    Rng rng(o.seed);
    Rng transient_rng(mix_seed(o.seed, 0x7a5));  // its own stream: the rest of the data stays as it was
    std::vector<Vec3> w;
    for (int k = 0; k < o.windows; ++k) {
        SimConfig c;
        c.seed = rng.next_u64() >> 2;
        c.boot = uint32_t(k);
        c.rate_hz = o.rates_hz[size_t(rng.uniform() * double(o.rates_hz.size()))];
        c.error.arw_rad_s_sqrt_hz = std::exp(rng.uniform(std::log(o.arw_min), std::log(o.arw_max)));
        c.error.bias_instability_rad_s = std::exp(rng.uniform(std::log(o.bi_min), std::log(o.bi_max)));
        c.error.flicker_terms = 8;
        if (transient_rng.uniform() < o.transient_probability) {
            c.error.transient_rad_s = transient_rng.uniform(0, o.transient_sigmas_max) * c.error.arw_rad_s_sqrt_hz;
            c.error.transient_tau_s = std::exp(transient_rng.uniform(std::log(0.1), std::log(1.0)));
        }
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
            truth += t.bias_rad_s - t.transient_rad_s;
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

namespace {
void shuffle(std::vector<size_t>& v, Rng& rng) {
    for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[size_t(rng.uniform() * double(i))]);
}

// Adam over every tensor but sigma_scale (fitted after training).
class Adam {
public:
    Adam(CnnParams& params, const TrainOptions& o) : o_(o), m_(params), v_(params), pt_(params.tensors()) {
        zero(m_);
        zero(v_);
        mt_ = m_.tensors();
        vt_ = v_.tensors();
    }
    // One step with the mean of the workers' gradients, summed in a fixed order.
    void step(std::vector<CnnParams>& grads, double scale) {
        ++step_;
        std::vector<decltype(pt_)> gt;
        for (auto& g : grads) gt.push_back(g.tensors());
        const double c1 = 1.0 - std::pow(o_.beta1, double(step_)), c2 = 1.0 - std::pow(o_.beta2, double(step_));
        for (size_t k = 0; k < pt_.size(); ++k) {
            if (pt_[k].first == "sigma_scale") continue;
            std::vector<double>& P = *pt_[k].second;
            for (size_t i = 0; i < P.size(); ++i) {
                double g = 0;
                for (const auto& t : gt) g += (*t[k].second)[i];
                g *= scale;
                double& mi = (*mt_[k].second)[i];
                double& vi = (*vt_[k].second)[i];
                mi = o_.beta1 * mi + (1 - o_.beta1) * g;
                vi = o_.beta2 * vi + (1 - o_.beta2) * g * g;
                P[i] -= o_.lr * (mi / c1) / (std::sqrt(vi / c2) + o_.eps);
            }
        }
    }

private:
    const TrainOptions& o_;
    CnnParams m_, v_;
    std::vector<std::pair<std::string, std::vector<double>*>> pt_, mt_, vt_;
    long step_ = 0;
};

// Gradients of one minibatch [b0, b1): worker t takes every threads-th sample.
double batch_gradients(const CnnParams& params, const std::vector<TrainSample>& data, const std::vector<size_t>& train,
                       size_t b0, size_t b1, std::vector<CnnParams>& grads, std::vector<CnnWorkspace>& wss) {
    const size_t threads = grads.size();
    std::vector<double> losses(threads, 0.0);
    auto work = [&](size_t t) {
        zero(grads[t]);
        CnnOutput out;
        Vec3 dc, dv;
        for (size_t i = b0 + t; i < b1; i += threads) {
            const TrainSample& s = data[train[i]];
            cnn_forward(params, s.in, wss[t], out);
            losses[t] += cnn_sample_loss(out, s.target, dc, dv);
            cnn_backward(params, s.in, wss[t], dc, dv, grads[t]);
        }
    };
    std::vector<std::thread> pool;
    for (size_t t = 1; t < threads; ++t) pool.emplace_back(work, t);
    work(0);
    for (auto& th : pool) th.join();
    double loss = 0;
    for (double l : losses) loss += l;
    return loss;
}

// Post-hoc sigma calibration on the validation split: the scale that puts
// 68.3 % of errors within 1 sigma (the log-variance head alone runs wide).
void calibrate_sigma(CnnParams& params, const std::vector<TrainSample>& data, const std::vector<size_t>& val,
                     CnnWorkspace& ws) {
    std::vector<double> ratios;
    CnnOutput out;
    for (size_t i : val) {
        cnn_forward(params, data[i].in, ws, out);
        for (int a = 0; a < 3; ++a)
            ratios.push_back(std::abs(out.correction[a] - data[i].target[a]) / std::exp(0.5 * out.log_var[a]));
    }
    if (ratios.empty()) return;
    const size_t q = size_t(0.683 * double(ratios.size()));
    std::nth_element(ratios.begin(), ratios.begin() + long(q), ratios.end());
    params.sigma_scale[0] = std::clamp(ratios[q], 0.1, 10.0);
}
}  // namespace

TrainReport train_cnn(CnnParams& params, std::vector<TrainSample>& data, const TrainOptions& o) {
    TrainReport rep;
    Rng rng(o.seed);
    std::vector<size_t> order(data.size());
    std::iota(order.begin(), order.end(), 0);
    shuffle(order, rng);
    const size_t n_val = size_t(double(data.size()) * o.val_fraction);
    const std::vector<size_t> val(order.begin(), order.begin() + long(n_val));
    std::vector<size_t> train(order.begin() + long(n_val), order.end());
    int max_len = 1;
    for (const auto& s : data) max_len = std::max(max_len, s.in.length);

    const size_t threads = size_t(std::max(1, o.threads));
    std::vector<CnnParams> grads(threads, params);
    std::vector<CnnWorkspace> wss(threads);
    for (auto& ws : wss) ws.reserve(params.arch, max_len);
    Adam adam(params, o);
    CnnParams best = params;
    double best_val = 1e300;
    int since_best = 0;
    for (int epoch = 0; epoch < o.epochs; ++epoch) {
        shuffle(train, rng);
        double train_loss = 0;
        for (size_t b0 = 0; b0 < train.size(); b0 += size_t(o.batch)) {
            const size_t b1 = std::min(train.size(), b0 + size_t(o.batch));
            train_loss += batch_gradients(params, data, train, b0, b1, grads, wss);
            adam.step(grads, 1.0 / double(b1 - b0));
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
    calibrate_sigma(params, data, val, wss[0]);
    const Eval ev = evaluate_set(params, data, val, wss[0]);
    rep.best_val_loss = ev.loss;
    rep.val_rmse_mrad_s = ev.se_cnn;
    rep.val_mean_rmse_mrad_s = ev.se_mean;
    return rep;
}

}  // namespace gyrod
