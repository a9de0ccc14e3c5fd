// Scoring of bias estimators in the form of the seed paper's Table I:
// for each window length T, RMSE of the bias (norm over three axes, mrad/s)
// against a long-window label, gamma = RMSE / RMSE(mean, same T) * 100, and the
// equivalent averaging time (the window the plain mean needs for that RMSE).
// Beside it, what a user feels: the heading drift, the angle that integrating
// the corrected rate accumulates over the drift_horizon_s after the window,
// measured on the recording itself.
#pragma once
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "model/base/result.h"
#include "model/calibrator.h"
#include "model/cnn.h"
#include "model/types.h"

namespace gyrod {

// Every estimator the evaluator scores, in one table: gyro-eval's --methods,
// the evaluator's checks and the figures' colours read it.
struct EvalMethod {
    std::string_view name;
    std::string_view what;   // for --help
    std::string_view color;  // in the figures
    bool needs_cnn;          // needs a weight file
};
inline constexpr EvalMethod kEvalMethods[] = {
    {"mean", "the window mean", "#1f77b4", false},
    {"median", "the per-axis median", "#ff7f0e", false},
    {"huber", "a Huber M-estimate", "#2ca02c", false},
    {"kalman", "what gyrod serves without the CNN: its Calibrator, from power-up, with the prior", "#d62728", false},
    {"cnn", "the CNN on the window", "#9467bd", true},
    {"fused", "what gyrod serves: its Calibrator, from power-up, with the CNN and the prior", "#8c564b", true},
};
const EvalMethod* find_eval_method(std::string_view name);
std::string eval_method_names();  // "mean, median, ..."

struct EvalRecording {
    std::vector<Vec3> gyro_rad_s;  // still recording, one entry per sample
    double rate_hz = 0;
    std::optional<Vec3> label_rad_s;  // known bias (simulation truth); else the long-window mean
    // This device's bias instability B, when known (rad/s): the Calibrator's
    // sigma floor and wander for this recording, as --bias-instability gives
    // them to gyrod; 0 = EvalOptions::calibrator's.
    double bias_instability_rad_s = 0;
    double rrw_rad_s_sqrt_s = 0;  // its rate random walk K, when known, likewise (rad/s/sqrt(s))
};

struct EvalOptions {
    std::vector<double> windows_s = {1, 3, 6, 10};                             // T values (s)
    std::vector<std::string> methods = {"mean", "median", "huber", "kalman"};  // also cnn, fused
    double label_seconds = 0;                   // label = mean of the first N s; 0 = whole recording
    int prior_boots = 0;                        // >0: recordings are boots of one device, in order
    int min_prior_boots = 0;                    // boots with fewer earlier boots feed history only
    double default_repeatability_rad_s = 5e-3;  // prior spread before history can tell (rad/s)
    CnnModel* cnn = nullptr;                    // for the cnn and fused methods
    CalibratorOptions calibrator;               // kalman and fused: the Calibrator as gyrod runs it
    double calibrated_within_s = 30;            // time to calibrated: looked for this long after power-up (s)
    double drift_horizon_s = 60;                // heading drift: integrated this long after the window (s)
};

struct EvalCell {
    double rmse_mrad_s = 0;
    double gamma_pct = 0;
    std::optional<double> equiv_s;  // empty: outside the range the mean was measured over
    size_t windows = 0;
    // RMS over windows of the norm (three axes) of the angle integrated from
    // the corrected rate over drift_horizon_s after each window (deg); empty
    // when no window leaves that much recording after it.
    std::optional<double> drift_deg;
    size_t drift_windows = 0;
    // The methods gyrod serves (kalman, fused) serve a sigma too: the share of
    // axis errors within 1 and 3 of it (a single IMU only).
    std::optional<double> within_1sigma, within_3sigma;
    // The recording and axis whose errors the sigma covers worst (fewest
    // within 3 sigma, then within 1), and the shares of all other axes:
    // whether a shortfall is one axis that walks or the sigma everywhere.
    struct AxisCoverage {
        size_t recording = 0;  // its index among the recordings scored
        int axis = 0;          // 0 x, 1 y, 2 z
        double within_1sigma = 0, within_3sigma = 0;
    };
    std::optional<AxisCoverage> worst_axis;
    std::optional<double> others_within_1sigma, others_within_3sigma;
    // Windows left out of every method's score at this T: a method gyrod
    // serves (kalman, fused) had no still data by the window's end (its
    // detector saw motion or a glitch throughout), so gyrod served the prior
    // alone, told by its sigma, not an estimate to score against the mean.
    size_t windows_without_still = 0;
};

// protocol ("all", "power-up") -> method -> T (as written, "1", "2.5") -> cell
using EvalTable = std::map<std::string, std::map<std::string, std::map<std::string, EvalCell>>>;

// From power-up to `calibrated`, for the methods gyrod serves (kalman, fused):
// its Calibrator on each scored boot's start, as the power-up protocol runs it.
struct CalibratedTime {
    double mean_s = 0;      // over the boots that calibrated (s)
    double max_s = 0;       // the slowest of them (s)
    size_t boots = 0;       // boots scored
    size_t calibrated = 0;  // of them, calibrated within calibrated_within_s
};

struct EvalResult {
    size_t recordings = 0;
    EvalTable protocols;
    std::map<std::string, CalibratedTime> time_to_calibrated;  // method -> its time
};

Result<EvalResult> evaluate(const std::vector<EvalRecording>& recordings, const EvalOptions& options);

// Simultaneous recordings of one still platform as one array (a virtual
// gyro): the members on a common time grid at the slowest member's rate
// (block means, no sample used twice), cut to the shortest, and their
// inverse-variance weights from each member's white noise.
struct ArrayAlignment {
    std::vector<EvalRecording> members;
    std::vector<double> weights;  // sum to 1
    double rate_hz = 0;
};
Result<ArrayAlignment> align_array(const std::vector<EvalRecording>& members);
// The array scored as one device: per window the members' estimates with
// their weights, against their labels with the same weights; drift from the
// weighted corrected rate. Same table as evaluate().
Result<EvalResult> evaluate_array(const ArrayAlignment& array, const EvalOptions& options);

// Leave one recording out: for each recording, the bias instability B of
// the others (the median of their axes' Allan fits, a term the fit drops
// counting as no measurement), as a device of the same kind would be told
// it (rad/s); 0 where none of the others measured one.
std::vector<double> bias_instability_from_the_others(const std::vector<EvalRecording>& recordings);

std::string window_key(double t_s);  // 1 -> "1", 2.5 -> "2.5"

}  // namespace gyrod
