#include "model/cnn.h"

#include <Eigen/Core>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "model/base/crc32.h"
#include "model/base/json.h"
#include "model/base/rng.h"

namespace gyrod {

namespace {
constexpr double kLeak = 0.1;
inline double lrelu_d(double z) { return z > 0 ? 1.0 : kLeak; }
int max_len(const CnnArch& a) { return int(a.max_window_s * a.model_rate_hz) + 1; }
}  // namespace

void CnnParams::init_shapes() {
    const CnnArch& a = arch;
    conv1_w.assign(size_t(a.c1 * 3 * a.kernel), 0.0);
    conv1_b.assign(size_t(a.c1), 0.0);
    conv2_w.assign(size_t(a.c2 * a.c1 * a.kernel), 0.0);
    conv2_b.assign(size_t(a.c2), 0.0);
    fc1_w.assign(size_t(a.hidden * a.head_inputs()), 0.0);
    fc1_b.assign(size_t(a.hidden), 0.0);
    bias_w.assign(size_t(3 * a.hidden), 0.0);
    bias_b.assign(3, 0.0);
    logvar_w.assign(size_t(3 * a.hidden), 0.0);
    logvar_b.assign(3, 0.0);
    gate_w.assign(size_t(3 * a.hidden), 0.0);
    gate_b.assign(3, -30.0);  // closed: an all-zero model is the plain mean
    sigma_scale.assign(1, 1.0);
}

void CnnParams::init_random(uint64_t seed) {
    init_shapes();
    Rng rng(seed);
    auto he = [&](std::vector<double>& w, int fan_in) {
        const double s = std::sqrt(2.0 / fan_in);
        for (double& v : w) v = rng.normal(0, s);
    };
    he(conv1_w, 3 * arch.kernel);
    he(conv2_w, arch.c1 * arch.kernel);
    he(fc1_w, arch.head_inputs());
    // Heads start near zero: the untrained network is the plain mean.
    for (double& v : bias_w) v = rng.normal(0, 1e-3);
    for (double& v : logvar_w) v = rng.normal(0, 1e-3);
    for (double& v : gate_w) v = rng.normal(0, 1e-3);
    std::fill(gate_b.begin(), gate_b.end(), -3.0);  // mostly closed at the start of training
}

std::vector<std::pair<std::string, std::vector<double>*>> CnnParams::tensors() {
    return {{"conv1_w", &conv1_w},        {"conv1_b", &conv1_b}, {"conv2_w", &conv2_w},
            {"conv2_b", &conv2_b},        {"fc1_w", &fc1_w},     {"fc1_b", &fc1_b},
            {"bias_w", &bias_w},          {"bias_b", &bias_b},   {"logvar_w", &logvar_w},
            {"logvar_b", &logvar_b},      {"gate_w", &gate_w},   {"gate_b", &gate_b},
            {"sigma_scale", &sigma_scale}};
}

std::vector<std::pair<std::string, const std::vector<double>*>> CnnParams::tensors() const {
    std::vector<std::pair<std::string, const std::vector<double>*>> out;
    for (auto& [n, t] : const_cast<CnnParams*>(this)->tensors()) out.emplace_back(n, t);
    return out;
}

size_t CnnParams::count() const {
    size_t n = 0;
    for (const auto& t : tensors()) n += t.second->size();
    return n;
}

void CnnWorkspace::reserve(const CnnArch& a, int L) {
    z1.assign(size_t(a.c1 * L), 0.0);
    a1 = z1;
    p1.assign(size_t(a.c1 * (L / 2 + 1)), 0.0);
    p1_arg.assign(p1.size(), 0);
    z2.assign(size_t(a.c2 * (L / 2 + 1)), 0.0);
    a2 = z2;
    pooled.assign(size_t(a.head_inputs()), 0.0);
    max_arg.assign(size_t(a.c2), 0);
    h_pre.assign(size_t(a.hidden), 0.0);
    h = h_pre;
}

void cnn_forward(const CnnParams& p, const CnnInput& in, CnnWorkspace& ws, CnnOutput& out) {
    // Eigen maps over preallocated buffers: vectorised, and no allocation
    // (coefficient-wise expressions and small matrix-vector products only).
    using Eigen::ArrayXd;
    using Eigen::Map;
    using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    const CnnArch& a = p.arch;
    const int L = in.length, L2 = L / 2, K = a.kernel, half = K / 2;
    const int stride = int(in.x.size() / 3);
    // One "same"-padded 1-D convolution layer with LeakyReLU, as segment updates per tap.
    auto conv = [&](const double* x, int x_stride, int c_in, int c_out, int len, const std::vector<double>& w,
                    const std::vector<double>& b, double* z, double* act) {
        for (int c = 0; c < c_out; ++c) {
            Map<ArrayXd> zc(z + size_t(c) * size_t(len), len);
            zc.setConstant(b[size_t(c)]);
            for (int ci = 0; ci < c_in; ++ci) {
                const double* xc = x + size_t(ci) * size_t(x_stride);
                const double* wk = &w[size_t((c * c_in + ci) * K)];
                for (int k = 0; k < K; ++k) {
                    const int shift = k - half;  // z[t] += w[k] * x[t + shift]
                    const int t0 = std::max(0, -shift), t1 = std::min(len, len - shift);
                    if (t1 > t0) zc.segment(t0, t1 - t0) += wk[k] * Map<const ArrayXd>(xc + t0 + shift, t1 - t0);
                }
            }
            Map<ArrayXd>(act + size_t(c) * size_t(len), len) = (zc > 0).select(zc, kLeak * zc);
        }
    };
    conv(in.x.data(), stride, 3, a.c1, L, p.conv1_w, p.conv1_b, ws.z1.data(), ws.a1.data());
    // max-pool 2
    for (int c = 0; c < a.c1; ++c)
        for (int t = 0; t < L2; ++t) {
            const size_t i0 = size_t(c * L + 2 * t), i1 = i0 + 1;
            const bool first = ws.a1[i0] >= ws.a1[i1];
            ws.p1[size_t(c * L2 + t)] = first ? ws.a1[i0] : ws.a1[i1];
            ws.p1_arg[size_t(c * L2 + t)] = int(first ? i0 : i1);
        }
    conv(ws.p1.data(), L2, a.c1, a.c2, L2, p.conv2_w, p.conv2_b, ws.z2.data(), ws.a2.data());
    // global mean and max pooling, then the extra features
    for (int c = 0; c < a.c2; ++c) {
        const Map<const ArrayXd> ac(&ws.a2[size_t(c * L2)], L2);
        Eigen::Index arg = 0;
        ws.pooled[size_t(a.c2 + c)] = ac.maxCoeff(&arg);
        ws.pooled[size_t(c)] = ac.mean();
        ws.max_arg[size_t(c)] = int(arg);
    }
    for (int i = 0; i < a.extra_features(); ++i) ws.pooled[size_t(2 * a.c2 + i)] = in.extra[size_t(i)];
    // fully connected, then the three heads
    const int U = a.head_inputs(), H = a.hidden;
    Map<Eigen::VectorXd> h_pre(ws.h_pre.data(), H), h(ws.h.data(), H);
    h_pre.noalias() = Map<const RowMat>(p.fc1_w.data(), H, U) * Map<const Eigen::VectorXd>(ws.pooled.data(), U);
    h_pre += Map<const Eigen::VectorXd>(p.fc1_b.data(), H);
    h = (h_pre.array() > 0).select(h_pre, kLeak * h_pre);
    const Vec3 r = Map<const RowMat>(p.bias_w.data(), 3, H) * h + Map<const Vec3>(p.bias_b.data());
    const Vec3 v = Map<const RowMat>(p.logvar_w.data(), 3, H) * h + Map<const Vec3>(p.logvar_b.data());
    const Vec3 gl = Map<const RowMat>(p.gate_w.data(), 3, H) * h + Map<const Vec3>(p.gate_b.data());
    for (int o = 0; o < 3; ++o) {
        out.gate[o] = in.disturbed ? 1.0 / (1.0 + std::exp(-gl[o])) : 0.0;
        out.correction[o] = out.gate[o] * (in.extra[size_t(o)] + r[o]);
        out.log_var[o] = std::clamp(v[o], -10.0, 10.0);
    }
    out.bias_rad_s = in.mean + out.correction.cwiseProduct(in.sigma_mean);
    out.sigma_rad_s = p.sigma_scale[0] * in.sigma_mean.cwiseProduct((0.5 * out.log_var.array()).exp().matrix());
}

namespace {
// The three heads (correction gate, correction, log variance) back to the hidden layer: dh.
void backward_heads(const CnnParams& p, const CnnInput& in, const CnnWorkspace& ws, const Vec3& dc, const Vec3& dv,
                    CnnParams& g, std::vector<double>& dh) {
    const int H = p.arch.hidden;
    dh.assign(size_t(H), 0.0);
    for (int o = 0; o < 3; ++o) {
        const double dvo = dv[o];
        double gl = p.gate_b[size_t(o)];
        for (int j = 0; j < H; ++j) gl += p.gate_w[size_t(o * H + j)] * ws.h[size_t(j)];
        double r = p.bias_b[size_t(o)];
        for (int j = 0; j < H; ++j) r += p.bias_w[size_t(o * H + j)] * ws.h[size_t(j)];
        const double sg = 1.0 / (1.0 + std::exp(-gl));
        const double dg = dc[o] * (in.extra[size_t(o)] + r) * sg * (1.0 - sg);  // c = sigmoid(g) * (d + r)
        const double dr = dc[o] * sg;
        g.bias_b[size_t(o)] += dr;
        g.logvar_b[size_t(o)] += dvo;
        g.gate_b[size_t(o)] += dg;
        for (int j = 0; j < H; ++j) {
            g.bias_w[size_t(o * H + j)] += dr * ws.h[size_t(j)];
            g.logvar_w[size_t(o * H + j)] += dvo * ws.h[size_t(j)];
            g.gate_w[size_t(o * H + j)] += dg * ws.h[size_t(j)];
            dh[size_t(j)] += p.bias_w[size_t(o * H + j)] * dr + p.logvar_w[size_t(o * H + j)] * dvo +
                             p.gate_w[size_t(o * H + j)] * dg;
        }
    }
}

// The hidden layer back to the pooled features: du.
void backward_fc1(const CnnParams& p, const CnnWorkspace& ws, const std::vector<double>& dh, CnnParams& g,
                  std::vector<double>& du) {
    const int H = p.arch.hidden, U = p.arch.head_inputs();
    du.assign(size_t(U), 0.0);
    for (int j = 0; j < H; ++j) {
        const double d = dh[size_t(j)] * lrelu_d(ws.h_pre[size_t(j)]);
        g.fc1_b[size_t(j)] += d;
        for (int i = 0; i < U; ++i) {
            g.fc1_w[size_t(j * U + i)] += d * ws.pooled[size_t(i)];
            du[size_t(i)] += p.fc1_w[size_t(j * U + i)] * d;
        }
    }
}

// Through the global pooling and conv2 to the first pooled layer: dp1.
void backward_conv2(const CnnParams& p, const CnnInput& in, const CnnWorkspace& ws, const std::vector<double>& du,
                    CnnParams& g, std::vector<double>& da2, std::vector<double>& dp1) {
    const CnnArch& a = p.arch;
    const int L2 = in.length / 2, K = a.kernel, half = K / 2;
    da2.assign(size_t(a.c2 * L2), 0.0);
    for (int c = 0; c < a.c2; ++c) {
        for (int t = 0; t < L2; ++t) da2[size_t(c * L2 + t)] = du[size_t(c)] / L2;
        da2[size_t(c * L2 + ws.max_arg[size_t(c)])] += du[size_t(a.c2 + c)];
        for (int t = 0; t < L2; ++t) da2[size_t(c * L2 + t)] *= lrelu_d(ws.z2[size_t(c * L2 + t)]);
    }
    dp1.assign(size_t(a.c1 * L2), 0.0);
    for (int c = 0; c < a.c2; ++c) {
        for (int t = 0; t < L2; ++t) {
            const double d = da2[size_t(c * L2 + t)];
            if (d == 0) continue;
            g.conv2_b[size_t(c)] += d;
            for (int ci = 0; ci < a.c1; ++ci) {
                const size_t wi = size_t((c * a.c1 + ci) * K);
                for (int k = 0; k < K; ++k) {
                    const int s = t + k - half;
                    if (s < 0 || s >= L2) continue;
                    g.conv2_w[wi + size_t(k)] += d * ws.p1[size_t(ci * L2 + s)];
                    dp1[size_t(ci * L2 + s)] += d * p.conv2_w[wi + size_t(k)];
                }
            }
        }
    }
}

// Through the max-pool to conv1's weights.
void backward_conv1(const CnnParams& p, const CnnInput& in, const CnnWorkspace& ws, const std::vector<double>& dp1,
                    CnnParams& g, std::vector<double>& da1) {
    const CnnArch& a = p.arch;
    const int L = in.length, L2 = L / 2, K = a.kernel, half = K / 2;
    const int stride = int(in.x.size() / 3);
    da1.assign(size_t(a.c1 * L), 0.0);
    for (int c = 0; c < a.c1; ++c)
        for (int t = 0; t < L2; ++t) da1[size_t(ws.p1_arg[size_t(c * L2 + t)])] += dp1[size_t(c * L2 + t)];
    for (int c = 0; c < a.c1; ++c)
        for (int t = 0; t < L; ++t) {
            const double d = da1[size_t(c * L + t)] * lrelu_d(ws.z1[size_t(c * L + t)]);
            if (d == 0) continue;
            g.conv1_b[size_t(c)] += d;
            for (int ci = 0; ci < 3; ++ci) {
                const size_t wi = size_t((c * 3 + ci) * K);
                const double* x = &in.x[size_t(ci * stride)];
                for (int k = 0; k < K; ++k) {
                    const int s = t + k - half;
                    if (s >= 0 && s < L) g.conv1_w[wi + size_t(k)] += d * x[s];
                }
            }
        }
}
}  // namespace

void cnn_backward(const CnnParams& p, const CnnInput& in, const CnnWorkspace& ws, const Vec3& d_correction,
                  const Vec3& dv, CnnParams& g) {
    // A shut fixed gate makes the correction a constant zero.
    const Vec3 dc = in.disturbed ? d_correction : Vec3::Zero();
    thread_local std::vector<double> dh, du, da2, dp1, da1;
    backward_heads(p, in, ws, dc, dv, g, dh);
    backward_fc1(p, ws, dh, g, du);
    backward_conv2(p, in, ws, du, g, da2, dp1);
    backward_conv1(p, in, ws, dp1, g, da1);
}

bool cnn_prepare(const CnnArch& a, std::span<const Vec3> w, double rate_hz, CnnInput& in,
                 std::vector<double>& scratch) {
    if (rate_hz < a.model_rate_hz * 0.99) return false;
    const double duration = double(w.size()) / rate_hz;
    const int L = int(duration * a.model_rate_hz + 1e-9);
    const int stride = int(in.x.size() / 3);
    if (L < int(a.model_rate_hz / 2) || L > stride) return false;  // 0.5 s .. max_window_s
    // Box average into L bins.
    thread_local std::vector<Vec3> res;
    if (res.capacity() < size_t(stride)) res.reserve(size_t(stride));
    res.assign(size_t(L), Vec3::Zero());
    thread_local std::vector<int> cnt;
    if (cnt.capacity() < size_t(stride)) cnt.reserve(size_t(stride));
    cnt.assign(size_t(L), 0);
    const double ratio = a.model_rate_hz / rate_hz;
    for (size_t i = 0; i < w.size(); ++i) {
        const int k = std::min(L - 1, int(double(i) * ratio));
        res[size_t(k)] += w[i];
        ++cnt[size_t(k)];
    }
    for (int k = 0; k < L; ++k) res[size_t(k)] /= std::max(1, cnt[size_t(k)]);
    const std::span<const Vec3> rs(res.data(), size_t(L));
    const WindowEstimate mean = estimate_mean(rs);
    const WindowEstimate med = estimate_median(rs, scratch);
    const WindowEstimate hub = estimate_huber(rs, scratch);
    in.length = L;
    in.mean = mean.bias_rad_s;
    in.peak_sigmas = 0;
    double huber_apart = 0;
    for (int ax = 0; ax < 3; ++ax) {
        // Robust scale from the median estimator's sigma (1.2533 s / sqrt(L)).
        const double s = std::max(med.sigma_rad_s[ax] / 1.2533 * std::sqrt(double(L)), 1e-9);
        in.sigma_mean[ax] = s / std::sqrt(double(L));
        for (int t = 0; t < L; ++t) {
            const double z = (res[size_t(t)][ax] - in.mean[ax]) / s;
            in.peak_sigmas = std::max(in.peak_sigmas, std::abs(z));
            in.x[size_t(ax * stride + t)] = a.clip * std::tanh(z / a.clip);
        }
        in.extra[size_t(ax)] = std::clamp((hub.bias_rad_s[ax] - in.mean[ax]) / in.sigma_mean[ax], -50.0, 50.0);
        in.extra[size_t(3 + ax)] = std::clamp((med.bias_rad_s[ax] - in.mean[ax]) / in.sigma_mean[ax], -50.0, 50.0);
        huber_apart = std::max(huber_apart, std::abs(in.extra[size_t(ax)]));
    }
    in.extra[6] = std::log(duration);
    in.disturbed = in.peak_sigmas > a.open_peak_sigmas || huber_apart > a.open_huber_sigmas;
    return true;
}

CnnModel::CnnModel(CnnParams params, CnnMetadata meta) : params_(std::move(params)), meta_(std::move(meta)) {
    reserve();
}

void CnnModel::reserve() {
    const int L = max_len(params_.arch);
    in_.x.assign(size_t(3 * L), 0.0);
    ws_.reserve(params_.arch, L);
    scratch_.reserve(size_t(L));
    // Warm the thread-local buffers of cnn_prepare once, so estimate() never allocates.
    std::vector<Vec3> warm(size_t(params_.arch.max_window_s * params_.arch.model_rate_hz), Vec3::Zero());
    cnn_prepare(params_.arch, warm, params_.arch.model_rate_hz, in_, scratch_);
}

bool CnnModel::estimate(std::span<const Vec3> window, double rate_hz, WindowEstimate& out) {
    if (!cnn_prepare(params_.arch, window, rate_hz, in_, scratch_)) return false;
    if (!in_.disturbed) {  // the fixed gate is shut: the plain mean, exactly
        out = estimate_mean(window);
        return out.bias_rad_s.allFinite() && out.sigma_rad_s.allFinite();
    }
    CnnOutput o;
    cnn_forward(params_, in_, ws_, o);
    if (!o.bias_rad_s.allFinite() || !o.sigma_rad_s.allFinite()) return false;
    out.bias_rad_s = o.bias_rad_s;
    // Never surer than the raw window mean's statistical sigma (sample std over
    // all raw samples, far less noisy than the network's robust 50 Hz scale): on
    // clean noise the mean is optimal, and an overconfident window would fail
    // the innovation gate of a fused prior and discard it.
    const WindowEstimate raw_mean = estimate_mean(window);
    out.sigma_rad_s = o.sigma_rad_s.cwiseMax(in_.sigma_mean).cwiseMax(raw_mean.sigma_rad_s);
    return true;
}

std::string CnnModel::serialize() const {
    using nlohmann::json;
    const CnnArch& a = params_.arch;
    json j;
    j["format"] = "gyrod-cnn";
    j["version"] = meta_.format_version;
    j["arch"] = {{"c1", a.c1},
                 {"c2", a.c2},
                 {"kernel", a.kernel},
                 {"hidden", a.hidden},
                 {"model_rate_hz", a.model_rate_hz},
                 {"clip", a.clip},
                 {"max_window_s", a.max_window_s},
                 {"open_peak_sigmas", a.open_peak_sigmas},
                 {"open_huber_sigmas", a.open_huber_sigmas},
                 {"layers",
                  "conv1d(3,c1,k)+lrelu, maxpool2, conv1d(c1,c2,k)+lrelu, global mean+max pool, "
                  "fc(2*c2+7,hidden)+lrelu, fc(hidden,3) residual, fc(hidden,3) log-variance, fc(hidden,3) gate on "
                  "(huber-mean)"}};
    j["metadata"] = {{"training_command", meta_.training_command},
                     {"seed", meta_.seed},
                     {"data", meta_.data_description},
                     {"windows_s", meta_.windows_s},
                     {"normalisation", meta_.normalisation},
                     {"created", meta_.created},
                     {"val_rmse_mrad_s", meta_.val_rmse_mrad_s},
                     {"val_mean_rmse_mrad_s", meta_.val_mean_rmse_mrad_s}};
    for (const auto& [name, t] : params_.tensors()) j["params"][name] = *t;
    char sum[16];
    std::snprintf(sum, sizeof sum, "%08x", crc32(json_text(j)));
    j["crc32"] = sum;
    return json_text(j) + "\n";
}

Result<CnnModel> CnnModel::parse(std::string_view text, const std::string& origin) {
    auto r = parse_weights(text);
    if (!r.ok() && !origin.empty()) return with_context(r.error(), origin + ": ");
    return r;
}

Result<CnnModel> CnnModel::parse_weights(std::string_view text) {
    using nlohmann::json;
    auto parsed = parse_json_strict(text);
    if (!parsed.ok()) return with_context(parsed.error(), "not a JSON weight file (truncated or corrupt?): ");
    json& j = *parsed;
    if (!j.is_object()) return make_error(EINVAL, "not a JSON weight file (truncated or corrupt?)");
    // Types checked first: json::value() throws on a value of another type.
    if (!j.contains("format") || !j["format"].is_string() || j["format"].get<std::string>() != "gyrod-cnn")
        return make_error(EINVAL, "not a gyrod-cnn weight file");
    if (!j.contains("crc32") || !j["crc32"].is_string()) return make_error(EINVAL, "weight file has no checksum");
    const std::string stored = j["crc32"].get<std::string>();
    j.erase("crc32");
    char sum[16];
    std::snprintf(sum, sizeof sum, "%08x", crc32(json_text(j)));
    if (stored != sum) return make_error(EINVAL, std::string("weight file checksum mismatch (corrupt)"));
    if (!j.contains("version") || !j["version"].is_number_integer() || j["version"].get<int64_t>() != 1)
        return make_error(EINVAL, "unsupported weight file version");
    CnnParams p;
    try {
        const json& a = j.at("arch");
        p.arch.c1 = a.at("c1").get<int>();
        p.arch.c2 = a.at("c2").get<int>();
        p.arch.kernel = a.at("kernel").get<int>();
        p.arch.hidden = a.at("hidden").get<int>();
        p.arch.model_rate_hz = a.at("model_rate_hz").get<double>();
        p.arch.clip = a.at("clip").get<double>();
        p.arch.max_window_s = a.at("max_window_s").get<double>();
        // Files from before the fixed gate leave it at its defaults.
        p.arch.open_peak_sigmas = a.value("open_peak_sigmas", p.arch.open_peak_sigmas);
        p.arch.open_huber_sigmas = a.value("open_huber_sigmas", p.arch.open_huber_sigmas);
    } catch (const json::exception& e) {
        return make_error(EINVAL, std::string("weight file architecture: ") + e.what());
    }
    const CnnArch& a = p.arch;
    if (a.c1 < 1 || a.c1 > 256 || a.c2 < 1 || a.c2 > 256 || a.kernel < 1 || a.kernel > 31 || a.hidden < 1 ||
        a.hidden > 1024 || !(a.model_rate_hz >= 10 && a.model_rate_hz <= 1000) || !(a.clip > 0) ||
        !(a.max_window_s >= 1 && a.max_window_s <= 600) || !(a.open_peak_sigmas >= 0 && a.open_peak_sigmas <= 1e3) ||
        !(a.open_huber_sigmas >= 0 && a.open_huber_sigmas <= 1e3))
        return make_error(EINVAL, "weight file architecture out of range");
    p.init_shapes();
    if (!j.contains("params") || !j["params"].is_object()) return make_error(EINVAL, "weight file has no params");
    for (auto& [name, t] : p.tensors()) {
        if (!j["params"].contains(name) || !j["params"][name].is_array())
            return make_error(EINVAL, "weight file lacks tensor " + name);
        const auto& arr = j["params"][name];
        if (arr.size() != t->size())
            return make_error(EINVAL, "tensor " + name + " has " + std::to_string(arr.size()) + " values, want " +
                                          std::to_string(t->size()));
        for (size_t i = 0; i < arr.size(); ++i) {
            if (!arr[i].is_number()) return make_error(EINVAL, "tensor " + name + " has a non-number");
            (*t)[i] = arr[i].get<double>();
            if (!std::isfinite((*t)[i])) return make_error(EINVAL, "tensor " + name + " has a non-finite value");
        }
    }
    CnnMetadata m;
    if (j.contains("metadata") && j["metadata"].is_object()) {
        const json& md = j["metadata"];
        // Informational: a field of the wrong type is left out, never thrown.
        const auto text = [&](const char* key) {
            return md.contains(key) && md[key].is_string() ? md[key].get<std::string>() : std::string();
        };
        const auto number = [&](const char* key) {
            return md.contains(key) && md[key].is_number() ? md[key].get<double>() : 0.0;
        };
        m.training_command = text("training_command");
        m.data_description = text("data");
        m.seed = md.contains("seed") && md["seed"].is_number_unsigned() ? md["seed"].get<uint64_t>() : 0;
        m.created = text("created");
        m.val_rmse_mrad_s = number("val_rmse_mrad_s");
        m.val_mean_rmse_mrad_s = number("val_mean_rmse_mrad_s");
        if (md.contains("windows_s") && md["windows_s"].is_array())
            for (const auto& v : md["windows_s"])
                if (v.is_number()) m.windows_s.push_back(v.get<double>());
    }
    return CnnModel(std::move(p), std::move(m));
}

}  // namespace gyrod
