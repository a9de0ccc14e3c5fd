// The prior for this boot, from earlier boots of the same device.
#pragma once
#include <vector>

#include "model/bias_prior.h"

namespace gyrod {

// A boot's early-offset log Bayes factor is kept within this (-): beyond,
// one boot would decide the device alone.
inline constexpr double kMaxEarlyOffsetLogBf = 50.0;

struct BootRecord {
    Vec3 bias_rad_s = Vec3::Zero();
    Vec3 sigma_rad_s = Vec3::Zero();
    double temp_c = 0;
    bool has_temp = false;
    double unix_s = 0;   // wall time the estimate was made (s)
    double still_s = 0;  // still time behind it (s)
    // The power-on transient this boot's calibrator saw, when it modelled one:
    // the amplitude's posterior mean and sigma (rad/s).
    bool has_transient = false;
    Vec3 transient_rad_s = Vec3::Zero();
    Vec3 transient_sigma_rad_s = Vec3::Zero();
    // That boot's log Bayes factor for an offset in its early still data
    // beyond the modelled transient, when it measured one (-).
    bool has_early_offset = false;
    double early_offset_log_bf = 0;
    // That boot's settling profile, when it had still data on both sides of
    // the settle point.
    SettlingProfile settling{};
};

struct PriorOptions {
    // The turn-on spread of a device is itself unknown: a log-normal prior on
    // it, placed so that the second boot's prior sigma is this spread's, and
    // updated by every boot after.
    double default_repeatability_rad_s = 5e-3;  // turn-on spread assumed for a device's second boot (rad/s)
    double repeatability_decades = 1.0;         // 1-sigma width of that prior, in decades (-)
    // Below the boots' own noise the scatter cannot tell a spread from none.
    // There the log-normal lets two boots that agree narrow the next one's
    // sigma at once. From six boots on, a device whose spread is about that
    // noise then gets a prior whose 68 % half-width covers 0.60 within 1
    // sigma and 0.95 within 3 (tests/unit/test_prior.cpp). Flat in the
    // spread there instead, the prior covers 0.99 within 3 sigma and the
    // calibrator's holds at 1, 3 and 10 s after power-up
    // (tests/sim/test_learned_settling.cpp), but the first second is served
    // about 0.04 more within 1 sigma (README, "Prior").
    bool spread_flat_below_noise = false;
    // From this many boots each boot is, of wild_boot_probability, a wild one
    // (a far wider spread): one wild boot cannot decide the spread, and the
    // others count in full. Below, the scatter is plain (a wild boot only
    // widens it).
    int robust_from_boots = 6;
    double wild_boot_probability = 0.05;  // (-); 0: plain at any count
    double wild_boot_sigmas = 10.0;       // a wild boot's spread, in default_repeatability_rad_s (-)
    // The next boot's bias, a mixture of normals over the spreads the boots
    // leave possible, is given to the calibrator as two: a core, and a tail
    // of this probability that keeps the mixture's tail_share half-width.
    double tail_probability = 0.1;       // (-); 0: one normal of the 68.27 % half-width
    double tail_share = 0.99;            // (-)
    double aging_rad_s_sqrt_day = 2e-4;  // drift of the turn-on mean with time since the last boot (rad/s/sqrt(day))
    int min_boots_for_slope = 4;         // boots with temperature needed to learn a slope (-)
    double min_temp_span_c = 3.0;        // temperature spread of those boots needed (degC)
};

// The prior from earlier boots:
//  - center: median of the boot biases;
//  - sigma: the next boot's bias is a new draw about the center. Its spread is
//    the posterior of the log-normal prior above given the boots' scatter
//    (plain below robust_from_boots boots, a wild one only widening it; from
//    there each boot a mixture of the spread and a wild boot's, so one wild
//    boot cannot decide it), and the sigma is the 68.27 % half-width of the
//    resulting mixture of normals: two boots that agree closely narrow it, one boot
//    alone leaves the prior. From two boots on, that mixture is also given as
//    two normals, a core and a wider tail (core_sigma_rad_s, tail_*), for the
//    tails a single normal lacks;
//  - temperature: with enough boots over a wide enough temperature span, a
//    robust (Theil-Sen) bias-vs-temperature slope per axis, as Android's
//    over-temperature calibration learns it; the center is then the bias at the
//    median temperature and the calibrator shifts it to the temperature it sees;
//  - elapsed time: sigma grows with the time since the last boot (now_unix_s;
//    0 leaves it out, the model holds no clock);
//  - the power-on transient: each boot's own measure of its amplitude, from
//    which the calibrator learns this device's (BiasPrior::transients), and
//    each boot's Bayes factor for an offset in its early still data, from
//    which it learns how often they hold one (early_offset_log_bfs), and
//    each boot's settling profile, from which it learns the shape
//    (settling_profiles).
BiasPrior prior_from_history(const std::vector<BootRecord>& history, const PriorOptions& options,
                             double now_unix_s = 0);

}  // namespace gyrod
