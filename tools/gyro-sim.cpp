// gyro-sim: writes a simulated recording (with the true bias) to CSV.
#include <gyrod/version.h>
#include <cstdio>

#include "drivers/csv_recording.h"
#include "drivers/sim_source.h"
#include "tools/command_line.h"

int main(int argc, char** argv) {
    gyrod::cli::App app{"gyro-sim - write a simulated gyro recording with its true bias"};
    app.set_version_flag("--version", std::string("gyro-sim ") + GYROD_VERSION_FULL);
    std::string scenario = "boot-still", out = "-", extra, device = "sim0";
    double seconds = 60, rate = 200;
    long long seed = 1, boot = 0;
    bool truth_only = false;
    app.add_option("--scenario", scenario, "preset or script (see docs/sim.md)")->capture_default_str();
    app.add_option("--seconds", seconds, "length (s)")->check(gyrod::cli::range(0.01, 1e6))->capture_default_str();
    app.add_option("--seed", seed, "device seed")->capture_default_str();
    app.add_option("--boot", boot, "power-cycle index")->capture_default_str();
    app.add_option("--device", device, "device name")->capture_default_str();
    app.add_option("--rate", rate, "sample rate (Hz)")->capture_default_str();
    app.add_option("--sim", extra, "more sim: options, e.g. noise=2e-3,bi=1e-4");
    app.add_option("-o,--out", out, "CSV file, - for stdout")->capture_default_str();
    app.add_flag("--print-truth", truth_only, "print the turn-on bias as JSON and exit");
    if (const gyrod::cli::Parsed parsed = app.parse(argc, argv); parsed.stop) return parsed.exit_code;

    std::string text = "sim:device=" + device + ",seed=" + std::to_string(seed) + ",boot=" + std::to_string(boot) +
                       ",rate=" + std::to_string(rate) + ",scenario=" + scenario + (extra.empty() ? "" : "," + extra);
    auto uri = gyrod::SourceUri::parse(text);
    if (!uri.ok()) {
        std::fprintf(stderr, "gyro-sim: %s\n", uri.error().message.c_str());
        return 2;
    }
    auto cfg = gyrod::sim_config_from_uri(*uri, nullptr);
    if (!cfg.ok()) {
        std::fprintf(stderr, "gyro-sim: %s\n", cfg.error().message.c_str());
        return 2;
    }
    gyrod::GyroSimulator sim(*cfg);
    if (truth_only) {
        const gyrod::Vec3 b = sim.turn_on_bias();
        std::printf("{\"device\":\"%s\",\"seed\":%lld,\"boot\":%lld,\"turn_on_bias_rad_s\":[%.9g,%.9g,%.9g]}\n",
                    device.c_str(), seed, boot, b.x(), b.y(), b.z());
        return 0;
    }
    const auto n = size_t(seconds * cfg->rate_hz);
    std::vector<gyrod::ImuSample> samples(n);
    std::vector<gyrod::Vec3> bias(n);
    std::vector<unsigned char> moving(n);
    gyrod::SimTruth truth;
    for (size_t i = 0; i < n; ++i) {
        sim.next(samples[i], truth);
        bias[i] = truth.bias_rad_s;
        moving[i] = truth.moving ? 1 : 0;
    }
    const std::string path = out == "-" ? "/dev/stdout" : out;
    if (auto st = gyrod::write_csv_recording(path, samples, &bias, &moving); !st.ok()) {
        std::fprintf(stderr, "gyro-sim: %s\n", st.error().message.c_str());
        return 1;
    }
    return 0;
}
