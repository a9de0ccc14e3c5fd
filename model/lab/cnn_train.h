// Training core of the bias CNN: dataset builder (seed paper Fig. 1, plus
// disturbance augmentation) and a minibatch Adam trainer with early stopping.
// Uses cnn_forward/cnn_backward, the same code as inference. Deterministic for a
// seed: threads get fixed halves of each batch and gradients are summed in order.
#pragma once
#include <functional>
#include <vector>

#include "model/cnn.h"
#include "model/gyro_sim.h"

namespace gyrod {

struct TrainSample {
    CnnInput in;                 // x sized to exactly 3 * length
    Vec3 target = Vec3::Zero();  // (label - mean) / sigma_mean
};

// Adds one window (raw samples at rate_hz, with its label) to the dataset.
bool add_training_window(const CnnArch& arch, std::span<const Vec3> window, double rate_hz, const Vec3& label,
                         std::vector<TrainSample>& out);

struct DisturbanceOptions {
    double probability = 0.3;          // share of windows that get a disturbance (-)
    double tap_peak_rad_s_max = 5.0;   // taps: half-sine, 20..100 ms, peak up to this (rad/s)
    double bump_rate_rad_s_max = 0.2;  // bumps: 0.1..0.4 s one-sided rotation, a knock to a new attitude (rad/s)
    double vib_amp_rad_s_max = 0.1;    // vibration: 5..30 Hz sinusoid (rad/s)
};

// Injects a random tap, bump or vibration into a raw window (label unchanged).
void add_disturbance(std::vector<Vec3>& window, double rate_hz, const DisturbanceOptions& o, Rng& rng);

struct SimDataOptions {
    int windows = 8000;                             // windows to generate (-)
    std::vector<double> windows_s = {1, 3, 6, 10};  // T, drawn uniformly (s)
    std::vector<double> rates_hz = {50, 100, 200, 400};
    double arw_min = 3e-4, arw_max = 5e-3;  // N range, log-uniform (rad/s/sqrt(Hz))
    double bi_min = 1e-5, bi_max = 3e-4;    // B range, log-uniform (rad/s)
    // Power-on transient (windows start at power-on): in this share of boots, an
    // amplitude up to transient_sigmas_max sigmas of a 1 s mean, tau 0.1..1 s log-uniform.
    double transient_probability = 0.5;  // (-)
    double transient_sigmas_max = 4.0;   // (-)
    DisturbanceOptions disturbance;
    uint64_t seed = 1;
};

// Simulated boots over a wide range of low-cost MEMS noise; the label is the
// window's mean true bias without the power-on transient, which settles away.
void build_sim_dataset(const CnnArch& arch, const SimDataOptions& o, std::vector<TrainSample>& out);

struct RealDataOptions {
    std::vector<double> windows_s = {1, 3, 6, 10};
    int copies = 20;                     // augmented copies per window (paper: 100) (-)
    double aug_bias_sigma_rad_s = 0.01;  // additive bias per copy (rad/s)
    double aug_noise_max_rad_s = 0.01;   // additive white noise per copy, sigma up to (rad/s)
    DisturbanceOptions disturbance;
    uint64_t seed = 2;
};

// Truncates each recording into windows of T (division factor K = len/T),
// labels them with the recording's long-window mean, and augments.
void build_real_dataset(const CnnArch& arch, const std::vector<std::vector<Vec3>>& recordings, double rate_hz,
                        const RealDataOptions& o, std::vector<TrainSample>& out);

struct TrainOptions {
    int epochs = 40;   // upper bound (-)
    int batch = 64;    // minibatch size (-)
    double lr = 3e-3;  // Adam step (-)
    double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
    int patience = 6;           // epochs without validation improvement before stopping (-)
    double val_fraction = 0.2;  // 80:20 split (-)
    int threads = 2;            // gradient workers (-)
    uint64_t seed = 1;
    std::function<void(int epoch, double train_loss, double val_loss, double val_rmse_mrad_s)> on_epoch;
};

struct TrainReport {
    int epochs_run = 0;
    double best_val_loss = 0;
    double val_rmse_mrad_s = 0;       // CNN bias RMSE on the validation split (norm over axes)
    double val_mean_rmse_mrad_s = 0;  // the plain mean's, same windows
};

// Loss of one sample: squared correction error + Gaussian NLL of the
// log-variance with the error held fixed (so sigma is calibrated without
// pulling the bias). Fills the gradients wrt the two outputs.
double cnn_sample_loss(const CnnOutput& out, const Vec3& target, Vec3& d_correction, Vec3& d_log_var);

TrainReport train_cnn(CnnParams& params, std::vector<TrainSample>& data, const TrainOptions& options);

}  // namespace gyrod
