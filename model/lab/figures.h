// The figures gyro-eval draws: bias RMSE and heading drift against the window
// length T (log-log, one line per method, as the seed paper's figure), and
// one recording's calibration over time (the served bias +/- sigma, with the
// still spans shaded).
#pragma once
#include <optional>
#include <string>
#include <vector>

#include "model/calibrator.h"
#include "model/lab/evaluation.h"
#include "model/lab/plot.h"

namespace gyrod {

// The "all" protocol's RMSE (and drift) per method against T; with `array`,
// the virtual gyro's lines beside them, dashed.
PlotSpec rmse_figure(const EvalResult& single, const EvalResult* array, size_t array_members,
                     const std::vector<std::string>& methods, const std::vector<double>& windows_s,
                     const std::string& title);

// What gyrod would serve, sample by sample, replaying a recording.
struct CalibrationTrace {
    std::vector<double> t_s;
    std::vector<Vec3> bias_rad_s, sigma_rad_s;
    std::vector<bool> still;
    std::vector<bool> estimated;  // a measured estimate is served (not the prior alone)
};
CalibrationTrace trace_calibration(const std::vector<ImuSample>& samples, double rate_hz,
                                   const CalibratorOptions& options, CnnModel* cnn);

// Three panels (x, y, z) of the served bias +/- sigma (mrad/s), at most
// `max_points` per line, the still spans shaded, and `label` as a dashed line.
PlotSpec convergence_figure(const CalibrationTrace& trace, const std::optional<Vec3>& label_rad_s,
                            const std::string& title, size_t max_points = 1500);

}  // namespace gyrod
