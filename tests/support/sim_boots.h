// Simulated boots of one device for the sim tier: the label is the true bias.
#pragma once
#include <vector>

#include "model/gyro_sim.h"
#include "model/lab/evaluation.h"

namespace gyrod::test {

inline std::vector<EvalRecording> sim_boots(SimConfig c, int n, double seconds) {
    std::vector<EvalRecording> out;
    for (int b = 0; b < n; ++b) {
        c.boot = uint32_t(b);
        GyroSimulator sim(c);
        EvalRecording r;
        r.rate_hz = c.rate_hz;
        r.gyro_rad_s.resize(size_t(seconds * c.rate_hz));
        ImuSample s;
        SimTruth t;
        for (auto& g : r.gyro_rad_s) {
            sim.next(s, t);
            g = s.gyro_rad_s;
        }
        r.label_rad_s = t.bias_rad_s;
        out.push_back(std::move(r));
    }
    return out;
}

}  // namespace gyrod::test
