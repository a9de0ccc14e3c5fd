// gyro-cnn-bench: CNN inference time on a T-second window against the plain
// mean of the same window, in the same run (medians of repeated batches).
#include <gyrod/version.h>
#include <algorithm>
#include <chrono>
#include <cstdio>

#include "model/base/file.h"
#include "model/base/rng.h"
#include "model/cnn.h"
#include "model/lab/weights_file.h"
#include "tools/command_line.h"

int main(int argc, char** argv) {
    gyrod::cli::App app{"gyro-cnn-bench - CNN inference time vs the window mean"};
    app.set_version_flag("--version", std::string("gyro-cnn-bench ") + GYROD_VERSION_FULL);
    std::string weights = gyrod::data_file_beside_binary(GYROD_WEIGHTS_BESIDE, GYROD_WEIGHTS_INSTALLED);
    double seconds = 10, rate = 200;
    int reps = 9, calls = 200;
    app.add_option("--weights", weights)->capture_default_str();
    app.add_option("--seconds", seconds, "window length (s)")->capture_default_str();
    app.add_option("--rate", rate, "sample rate (Hz)")->capture_default_str();
    app.add_option("--reps", reps, "timed batches (median reported)")->capture_default_str();
    if (const gyrod::cli::Parsed parsed = app.parse(argc, argv); parsed.stop) return parsed.exit_code;
    auto model = gyrod::load_weights(weights);
    if (!model.ok()) {
        std::fprintf(stderr, "gyro-cnn-bench: %s\n", model.error().message.c_str());
        return 2;
    }
    gyrod::Rng rng(1);
    std::vector<gyrod::Vec3> w(size_t(seconds * rate));
    for (auto& v : w) v = gyrod::Vec3(0.01 + rng.normal(0, 0.014), rng.normal(0, 0.014), rng.normal(0, 0.014));
    auto time_us = [&](auto&& fn) {
        std::vector<double> t;
        for (int r = 0; r < reps; ++r) {
            const auto a = std::chrono::steady_clock::now();
            for (int i = 0; i < calls; ++i) fn();
            t.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - a).count() /
                        calls);
        }
        std::nth_element(t.begin(), t.begin() + long(t.size() / 2), t.end());
        return t[t.size() / 2];
    };
    gyrod::WindowEstimate e;
    volatile double sink = 0;
    const double cnn_us = time_us([&] {
        model->estimate(w, rate, e);
        sink = sink + e.bias_rad_s.x();
    });
    const double mean_us = time_us([&] { sink = sink + gyrod::estimate_mean(w).bias_rad_s.x(); });
    std::printf("window %.1f s at %.0f Hz (%zu samples), one thread, median of %d x %d calls\n", seconds, rate,
                w.size(), reps, calls);
    std::printf("cnn   %10.1f us per window\nmean  %10.1f us per window\nratio %10.1f x\n", cnn_us, mean_us,
                cnn_us / mean_us);
    return 0;
}
