// The prior for this boot, from earlier boots of the same device.
#pragma once
#include <vector>

#include "model/bias_prior.h"

namespace gyrod {

struct BootRecord {
    Vec3 bias_rad_s = Vec3::Zero();
    Vec3 sigma_rad_s = Vec3::Zero();
    double temp_c = 0;
    bool has_temp = false;
    double unix_s = 0;   // wall time the estimate was made (s)
    double still_s = 0;  // still time behind it (s)
};

struct PriorOptions {
    double default_repeatability_rad_s = 5e-3;  // turn-on spread before history can tell (rad/s)
    int min_boots_for_spread = 3;               // boots needed to estimate the spread (-)
    double aging_rad_s_sqrt_day = 2e-4;  // drift of the turn-on mean with time since the last boot (rad/s/sqrt(day))
    int min_boots_for_slope = 4;         // boots with temperature needed to learn a slope (-)
    double min_temp_span_c = 3.0;        // temperature spread of those boots needed (degC)
};

// The prior from earlier boots:
//  - center: median of the boot biases; sigma from their spread (MAD, inflated
//    for few boots), or the default repeatability before history can tell;
//  - temperature: with enough boots over a wide enough temperature span, a
//    robust (Theil-Sen) bias-vs-temperature slope per axis, as Android's
//    over-temperature calibration learns it; the center is then the bias at the
//    median temperature and the calibrator shifts it to the temperature it sees;
//  - elapsed time: sigma grows with the time since the last boot (now_unix_s;
//    0 leaves it out, the model holds no clock).
BiasPrior prior_from_history(const std::vector<BootRecord>& history, const PriorOptions& options,
                             double now_unix_s = 0);

}  // namespace gyrod
