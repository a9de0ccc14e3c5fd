// gyro-allan: overlapping Allan deviation of a still recording, and a fit of N, B, K (Q).
#include <gyrod/version.h>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "drivers/csv_recording.h"
#include "drivers/sim_source.h"
#include "model/lab/allan.h"
#include "tools/command_line.h"

int main(int argc, char** argv) {
    gyrod::cli::App app{"gyro-allan - Allan deviation and IEEE-952 noise terms of a still recording"};
    app.set_version_flag("--version", std::string("gyro-allan ") + GYROD_VERSION_FULL);
    std::string file, sim_uri;
    double seconds = 600;
    int per_decade = 10;
    bool json_out = false;
    app.add_option("recording", file, "CSV recording of a still gyro");
    app.add_option("--sim", sim_uri, "simulate instead, e.g. sim:noise=2e-3,bi=1e-4");
    app.add_option("--seconds", seconds, "length of the simulated record (s)")->capture_default_str();
    app.add_option("--per-decade", per_decade, "cluster sizes per decade")->capture_default_str();
    app.add_flag("--json", json_out, "one JSON object");
    if (const gyrod::cli::Parsed parsed = app.parse(argc, argv); parsed.stop) return parsed.exit_code;

    std::vector<gyrod::Vec3> rates;
    double rate_hz = 0;
    if (!sim_uri.empty()) {
        auto uri = gyrod::SourceUri::parse(sim_uri);
        if (!uri.ok()) {
            std::fprintf(stderr, "gyro-allan: %s\n", uri.error().message.c_str());
            return 2;
        }
        auto cfg = gyrod::sim_config_from_uri(*uri, nullptr);
        if (!cfg.ok()) {
            std::fprintf(stderr, "gyro-allan: %s\n", cfg.error().message.c_str());
            return 2;
        }
        gyrod::GyroSimulator sim(*cfg);
        rate_hz = cfg->rate_hz;
        rates.resize(size_t(seconds * rate_hz));
        gyrod::ImuSample s;
        gyrod::SimTruth t;
        for (auto& r : rates) {
            sim.next(s, t);
            r = s.gyro_rad_s;
        }
    } else if (!file.empty()) {
        auto rec = gyrod::read_csv_recording(file);
        if (!rec.ok()) {
            std::fprintf(stderr, "gyro-allan: %s\n", rec.error().message.c_str());
            return 2;
        }
        rate_hz = rec->rate_hz;
        for (const auto& s : rec->samples) rates.push_back(s.gyro_rad_s);
    } else {
        std::fprintf(stderr, "gyro-allan: give a recording or --sim URI\n");
        return 2;
    }
    const auto adev = gyrod::allan_deviation(rates, rate_hz, per_decade);
    const auto fit = gyrod::fit_noise_terms(adev);
    if (json_out) {
        nlohmann::json j;
        j["rate_hz"] = rate_hz;
        j["samples"] = rates.size();
        for (const auto& p : adev)
            j["adev"].push_back(
                {{"tau_s", p.tau_s}, {"adev_rad_s", {p.adev_rad_s.x(), p.adev_rad_s.y(), p.adev_rad_s.z()}}});
        auto v = [](const gyrod::Vec3& x) { return nlohmann::json::array({x.x(), x.y(), x.z()}); };
        j["fit"] = {{"arw_rad_s_sqrt_hz", v(fit.arw_rad_s_sqrt_hz)},
                    {"bias_instability_rad_s", v(fit.bias_instability_rad_s)},
                    {"rrw_rad_s_sqrt_s", v(fit.rrw_rad_s_sqrt_s)},
                    {"quantization_rad", v(fit.quantization_rad)}};
        std::puts(j.dump(1).c_str());
        return 0;
    }
    std::printf("%zu samples at %.1f Hz\n%10s %14s %14s %14s\n", rates.size(), rate_hz, "tau [s]", "adev x [rad/s]",
                "adev y", "adev z");
    for (const auto& p : adev)
        std::printf("%10.3f %14.4e %14.4e %14.4e\n", p.tau_s, p.adev_rad_s.x(), p.adev_rad_s.y(), p.adev_rad_s.z());
    auto row = [](const char* name, const gyrod::Vec3& v, const char* unit) {
        std::printf("%-28s %12.4e %12.4e %12.4e  %s\n", name, v.x(), v.y(), v.z(), unit);
    };
    std::printf("\nfit\n");
    row("N angle random walk", fit.arw_rad_s_sqrt_hz, "rad/s/sqrt(Hz)");
    row("B bias instability", fit.bias_instability_rad_s, "rad/s");
    row("K rate random walk", fit.rrw_rad_s_sqrt_s, "rad/s/sqrt(s)");
    row("Q quantization", fit.quantization_rad, "rad");
    return 0;
}
