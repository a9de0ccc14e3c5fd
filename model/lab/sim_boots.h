// Simulated boots of one device, for the evaluator, gyro-eval --sim and the
// sim tier alike: one generator, one label.
#pragma once
#include <vector>

#include "model/gyro_sim.h"
#include "model/lab/evaluation.h"

namespace gyrod {

// Boots 0..n-1 of the device `c` describes, `seconds` long each, labelled
// with their truth: the mean true bias over the boot, as a real recording's
// label is the mean of all of it. Each tells the calibrator the device's B
// and K, as gyrod's sim: source does.
std::vector<EvalRecording> simulate_boots(SimConfig c, int n, double seconds);

}  // namespace gyrod
