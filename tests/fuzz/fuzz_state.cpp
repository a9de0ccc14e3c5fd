// State files: garbage never crashes the parser, and whatever parses
// serialises and parses back to the same device. Whatever parses as a file
// or as an import (no checksum needed, so the history's values are
// fuzzed too) gives, as a device's history, a prior from which the
// calibrator serves only what is plausible.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>
#include <vector>

#include "daemon/state_store.h"
#include "model/calibrator.h"
#include "model/prior.h"

namespace {
void serve_from(const std::vector<gyrod::BootRecord>& history) {
    const gyrod::CalibratorOptions options;
    constexpr double kRateHz = 100;
    gyrod::Calibrator cal(options, kRateHz, gyrod::prior_from_history(history, gyrod::PriorOptions{}));
    gyrod::ImuSample sample;
    sample.has_accel = true;
    sample.accel_m_s2 = gyrod::Vec3(0, 0, 9.81);
    for (int i = 0; i < 250; ++i) {  // 2.5 s still, past the settle point: every mixture in play
        sample.t_ns = int64_t(i) * 10'000'000;
        const double wiggle = 1e-3 * double((i * 7919) % 21 - 10);  // deterministic, zero-mean noise
        sample.gyro_rad_s = gyrod::Vec3(0.01 + wiggle, -0.02 - wiggle, 0.005 + 0.5 * wiggle);
        cal.update(sample);
    }
    const gyrod::BiasEstimate& e = cal.estimate();
    if (!gyrod::is_plausible(e.bias_rad_s, e.sigma_rad_s, options.max_abs_bias_rad_s)) std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    if (auto s = gyrod::parse_state(text); s.ok()) {
        auto again = gyrod::parse_state(gyrod::serialize_state(*s));
        if (!again.ok() || again->device_id != s->device_id) std::abort();
        serve_from(s->history);
    }
    if (auto imported = gyrod::parse_state_import(text, gyrod::CalibratorOptions{}.max_abs_bias_rad_s); imported.ok())
        serve_from(imported->history);
    return 0;
}
