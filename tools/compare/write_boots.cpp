// Writes sim boots of every family to stdout (compare-calibrator's source).
#include <cstdio>
#include <cstdlib>

#include "model/gyro_sim.h"
#include "support/sim_boots.h"
#include "tools/compare/families.h"

int main(int argc, char** argv) {
    using namespace gyrod;
    const int boots = argc > 1 ? std::atoi(argv[1]) : 300;
    const double seconds = argc > 2 ? std::atof(argv[2]) : 60;
    for (int f = 0; f < compare::kFamilyCount; ++f) {
        const compare::PriorKind& pk = compare::prior_of(f);
        const compare::TransientKind& tk = compare::transient_of(f);
        for (int boot = 0; boot < boots; ++boot) {
            SimConfig c;
            c.seed = 5150;
            c.boot = uint32_t(boot);
            c.rate_hz = compare::kRateHz;
            c.error.arw_rad_s_sqrt_hz = compare::kArw;
            c.error.transient_rad_s = tk.sigmas * compare::kArw;
            c.error.transient_shape = TransientShape(tk.shape);
            c.error.transient_onset_s = tk.onset_s;
            c.error.transient_duration_s = tk.duration_s;
            GyroSimulator sim(c);
            const BiasPrior prior = test::prior_about_truth(sim, pk.sigma_in_1s * compare::kArw, 31);
            compare::BootHeader h{};
            h.family = f;
            h.samples = int(seconds * c.rate_hz);
            h.prior_valid = prior.valid;
            for (int a = 0; a < 3; ++a) {
                h.prior_bias_rad_s[a] = prior.bias_rad_s[a];
                h.prior_sigma_rad_s[a] = prior.sigma_rad_s[a];
            }
            h.bias_instability_rad_s = c.error.bias_instability_rad_s;
            h.rrw_rad_s_sqrt_s = c.error.rrw_rad_s_sqrt_s;
            if (std::fwrite(&h, sizeof h, 1, stdout) != 1) return 1;
            ImuSample s;
            SimTruth t;
            for (int i = 0; i < h.samples; ++i) {
                sim.next(s, t);
                compare::SampleRecord r{};
                r.t_ns = s.t_ns;
                r.accel_t_ns = s.accel_t_ns;
                r.temp_c = s.temp_c;
                r.has_accel = s.has_accel;
                r.has_temp = s.has_temp;
                for (int a = 0; a < 3; ++a) {
                    r.gyro_rad_s[a] = s.gyro_rad_s[a];
                    r.accel_m_s2[a] = s.accel_m_s2[a];
                    r.true_bias_rad_s[a] = t.bias_rad_s[a];
                }
                if (std::fwrite(&r, sizeof r, 1, stdout) != 1) return 1;
            }
        }
    }
    return 0;
}
