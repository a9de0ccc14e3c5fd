#include "model/lab/sim_boots.h"

namespace gyrod {

std::vector<EvalRecording> simulate_boots(SimConfig c, int n, double seconds) {
    std::vector<EvalRecording> out;
    for (int b = 0; b < n; ++b) {
        c.boot = uint32_t(b);
        GyroSimulator sim(c);
        EvalRecording r;
        r.rate_hz = c.rate_hz;
        // Told what the device is, as gyrod's sim: source tells its calibrator.
        r.bias_instability_rad_s = c.error.bias_instability_rad_s;
        r.rrw_rad_s_sqrt_s = c.error.rrw_rad_s_sqrt_s;
        r.gyro_rad_s.resize(size_t(seconds * c.rate_hz));
        ImuSample s;
        SimTruth t;
        Vec3 true_sum = Vec3::Zero();
        for (auto& g : r.gyro_rad_s) {
            sim.next(s, t);
            g = s.gyro_rad_s;
            true_sum += t.bias_rad_s;
        }
        r.label_rad_s = true_sum / double(r.gyro_rad_s.size());
        out.push_back(std::move(r));
    }
    return out;
}

}  // namespace gyrod
