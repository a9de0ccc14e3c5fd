// The bias CNN of the seed paper (Section III, Fig. 2), in residual form.
//
// Input: a still window at any rate from 50 to 1000 Hz, box-averaged to the
// model rate (50 Hz), per axis mean-removed and divided by its robust (MAD)
// standard deviation s, then soft-clipped (c * tanh(x / c)).
// Encoder: conv1d(3->C1, k) + LeakyReLU, max-pool 2, conv1d(C1->C2, k) +
// LeakyReLU, then global mean and max pooling over time (any window length).
// Head: fully connected over [pooled features, (huber - mean)/sigma_mean,
// (median - mean)/sigma_mean, log T] -> hidden + LeakyReLU -> three outputs:
//   gate g (3) and residual r (3): correction c = sigmoid(g) * ((huber - mean)/sigma_mean + r),
//     bias = mean + c * sigma_mean, sigma_mean = s / sqrt(n);
//   log-variance v (3): sigma = sigma_mean * exp(v / 2).
// The gate lets the encoder choose the robust estimate when it sees a tap or
// bump, and refine it; a closed gate is exactly the plain mean with its own sigma.
// A fixed gate comes first: unless the window shows a disturbance beyond its
// noise (a sample beyond open_peak_sigmas robust sigmas of the mean, or the
// Huber estimate beyond open_huber_sigmas sigma_mean from the mean), the
// correction is zero. On clean noise the mean is optimal, so the network only
// ever acts where it can help.
#pragma once
#include <array>
#include <span>
#include <string>
#include <vector>

#include "model/base/result.h"
#include "model/estimators.h"
#include "model/types.h"

namespace gyrod {

struct CnnArch {
    int c1 = 8;                               // channels after conv1 (-)
    int c2 = 16;                              // channels after conv2 (-)
    int kernel = 5;                           // conv kernel length, samples at the model rate (-)
    int hidden = 32;                          // fully connected hidden units (-)
    double model_rate_hz = 50.0;              // windows are resampled to this rate (Hz)
    double clip = 8.0;                        // soft clip of normalised inputs (robust sigmas)
    double max_window_s = 60.0;               // longest window inference accepts (s)
    double open_peak_sigmas = 6.0;            // fixed gate: a model-rate sample this far out opens it (robust sigmas)
    double open_huber_sigmas = 2.0;           // fixed gate: huber - mean this far apart opens it (sigma_mean)
    int extra_features() const { return 7; }  // huber diff (3), median diff (3), log T
    int head_inputs() const { return 2 * c2 + extra_features(); }
};

// All learnable parameters, flat, in a fixed order (see CnnParams::tensors()).
struct CnnParams {
    CnnArch arch;
    std::vector<double> conv1_w, conv1_b, conv2_w, conv2_b, fc1_w, fc1_b, bias_w, bias_b, logvar_w, logvar_b, gate_w,
        gate_b;
    std::vector<double> sigma_scale;  // post-hoc calibration of sigma (1 value), fitted after training, not by Adam

    void init_shapes();               // sizes from arch, zeros
    void init_random(uint64_t seed);  // He-style initialisation; heads start at zero
    size_t count() const;
    // Name and storage of each tensor, in file order.
    std::vector<std::pair<std::string, std::vector<double>*>> tensors();
    std::vector<std::pair<std::string, const std::vector<double>*>> tensors() const;
};

// The network input for one window, after resampling and normalisation,
// plus what is needed to turn outputs into a bias. Preallocated by the model.
struct CnnInput {
    int length = 0;                  // samples at the model rate
    std::vector<double> x;           // [3][max_len], channel-major
    Vec3 mean = Vec3::Zero();        // window mean (rad/s)
    Vec3 sigma_mean = Vec3::Zero();  // s / sqrt(n) per axis (rad/s)
    std::array<double, 7> extra{};   // head's extra features
    double peak_sigmas = 0;          // largest |sample - mean| over the window, in robust sigmas
    bool disturbed = true;           // the fixed gate is open: the network's correction applies
};

struct CnnOutput {
    Vec3 correction = Vec3::Zero();  // in sigma_mean units
    Vec3 gate = Vec3::Zero();        // sigmoid of the gate logits
    Vec3 log_var = Vec3::Zero();
    Vec3 bias_rad_s = Vec3::Zero();
    Vec3 sigma_rad_s = Vec3::Zero();
};

// Activations of one forward pass, kept for backprop. Sized once.
struct CnnWorkspace {
    std::vector<double> z1, a1, p1, z2, a2, pooled, h_pre, h;
    std::vector<int> p1_arg, max_arg;
    void reserve(const CnnArch& arch, int max_len);
};

// Forward pass shared by inference and training, on Eigen maps over the
// workspace. Allocates nothing when the workspace was reserved for at least in.length.
void cnn_forward(const CnnParams& p, const CnnInput& in, CnnWorkspace& ws, CnnOutput& out);

// Gradients of loss wrt all parameters (same layout as CnnParams::tensors()),
// given dL/dcorrection and dL/dlog_var; accumulates into grad.
void cnn_backward(const CnnParams& p, const CnnInput& in, const CnnWorkspace& ws, const Vec3& d_correction,
                  const Vec3& d_log_var, CnnParams& grad);

// Resamples and normalises a raw window (rate_hz) into `in`. Scratch is reused.
// Returns false if the window is too short (< 0.5 s) or too long (> max_window_s), or the rate below the model rate.
bool cnn_prepare(const CnnArch& arch, std::span<const Vec3> window, double rate_hz, CnnInput& in,
                 std::vector<double>& scratch);

struct CnnMetadata {
    int format_version = 1;
    std::string training_command, data_description, created;
    uint64_t seed = 0;
    std::vector<double> windows_s;
    double val_rmse_mrad_s = 0, val_mean_rmse_mrad_s = 0;
    std::string normalisation = "box-average to model rate; per-axis mean removed, / MAD sigma; c*tanh(x/c)";
};

// Weight files are a few hundred kB; anything near this is not one.
constexpr size_t kMaxWeightFileBytes = size_t(16) << 20;

// A loaded model: parameters plus preallocated buffers, so estimate() allocates nothing.
class CnnModel {
public:
    // The text of a weight file (read by the caller: the model does no I/O);
    // errors are prefixed with `origin` (the file's path) when given.
    static Result<CnnModel> parse(std::string_view text, const std::string& origin = "");
    std::string serialize() const;  // with metadata and CRC-32

    CnnModel() = default;
    CnnModel(CnnParams params, CnnMetadata meta);

    // Bias and sigma of a still window. Returns false if the window does not fit.
    bool estimate(std::span<const Vec3> window, double rate_hz, WindowEstimate& out);
    // Whether the last estimate() saw a disturbance; if not, it returned the plain mean.
    bool last_disturbed() const { return in_.disturbed; }
    const CnnParams& params() const { return params_; }
    CnnParams& params() { return params_; }
    const CnnMetadata& metadata() const { return meta_; }

private:
    static Result<CnnModel> parse_weights(std::string_view text);
    void reserve();
    CnnParams params_;
    CnnMetadata meta_;
    CnnInput in_;
    CnnWorkspace ws_;
    std::vector<double> scratch_;
};

}  // namespace gyrod
