// gyro-eval: scores bias estimators on recordings or simulated boots, as Table I.
#include <gyrod/version.h>
#include <CLI/CLI.hpp>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>

#include "drivers/csv_recording.h"
#include "drivers/sim_source.h"
#include "model/base/file.h"
#include "model/lab/evaluation.h"
#include "model/lab/weights_file.h"

int main(int argc, char** argv) {
    CLI::App app{"gyro-eval - bias RMSE vs window length (seed paper Table I form)"};
    app.set_version_flag("--version", std::string("gyro-eval ") + GYROD_VERSION_FULL);
    std::vector<std::string> files;
    std::vector<double> windows = {1, 3, 6, 10};
    std::vector<std::string> methods = {"mean", "median", "huber", "kalman"};
    int sim_boots = 0, prior_boots = 0;
    double sim_seconds = 120, label_seconds = 0;
    std::string sim_options = "sim:";
    bool json_out = false, sim_label_mean = false;
    std::string weights = gyrod::data_file_beside_binary(GYROD_WEIGHTS_BESIDE, GYROD_WEIGHTS_INSTALLED);
    app.add_option("--weights", weights, "CNN weight file for the cnn and fused methods")->capture_default_str();
    app.add_flag("--sim-label-mean", sim_label_mean,
                 "score simulated boots against their long-window mean, not the truth");
    app.add_option("recordings", files, "CSV recordings (in boot order with --prior-boots)");
    app.add_option("--windows", windows, "window lengths T (s)")->delimiter(',')->capture_default_str();
    app.add_option("--methods", methods, "mean, median, huber, kalman")->delimiter(',')->capture_default_str();
    app.add_option("--sim", sim_boots, "evaluate N simulated boots of one device instead of files");
    app.add_option("--sim-seconds", sim_seconds, "length of each simulated boot (s)")->capture_default_str();
    app.add_option("--sim-source", sim_options, "sim: URI of the simulated device (boot= is set per boot)")
        ->capture_default_str();
    app.add_option("--label-seconds", label_seconds, "label = mean of the first N s (default: whole recording)");
    int min_prior_boots = 0;
    app.add_option("--prior-boots", prior_boots, "prior for each boot from the K before it");
    app.add_option("--min-prior-boots", min_prior_boots, "score only boots with at least this many earlier ones");
    double drift_horizon_s = 60;
    app.add_option("--drift-horizon", drift_horizon_s,
                   "heading drift: the corrected rate integrated this long after each window (s)")
        ->capture_default_str()
        ->check(CLI::Range(0.0, 3600.0));
    app.add_flag("--json", json_out, "one JSON object");
    CLI11_PARSE(app, argc, argv);

    std::vector<gyrod::EvalRecording> recs;
    if (sim_boots > 0) {
        for (int b = 0; b < sim_boots; ++b) {
            auto uri = gyrod::SourceUri::parse(sim_options + (sim_options.back() == ':' ? "" : ",") +
                                               "boot=" + std::to_string(b));
            if (!uri.ok()) {
                std::fprintf(stderr, "gyro-eval: %s\n", uri.error().message.c_str());
                return 2;
            }
            auto cfg = gyrod::sim_config_from_uri(*uri, nullptr);
            if (!cfg.ok()) {
                std::fprintf(stderr, "gyro-eval: %s\n", cfg.error().message.c_str());
                return 2;
            }
            gyrod::GyroSimulator sim(*cfg);
            gyrod::EvalRecording r;
            r.rate_hz = cfg->rate_hz;
            r.gyro_rad_s.resize(size_t(sim_seconds * cfg->rate_hz));
            gyrod::ImuSample s;
            gyrod::SimTruth t;
            gyrod::Vec3 true_sum = gyrod::Vec3::Zero();
            for (auto& g : r.gyro_rad_s) {
                sim.next(s, t);
                g = s.gyro_rad_s;
                true_sum += t.bias_rad_s;
            }
            // Simulated boots are scored against the truth (the mean true bias over the boot).
            if (!sim_label_mean) r.label_rad_s = true_sum / double(r.gyro_rad_s.size());
            recs.push_back(std::move(r));
        }
    }
    for (const auto& f : files) {
        auto rec = gyrod::read_csv_recording(f);
        if (!rec.ok()) {
            std::fprintf(stderr, "gyro-eval: %s\n", rec.error().message.c_str());
            return 2;
        }
        const auto& rep = rec->report;
        std::fprintf(
            stderr,
            "gyro-eval: %s: %zu samples at %.1f Hz (%s); skipped %zu non-finite, %zu zero-start, %zu malformed\n",
            f.c_str(), rep.kept, rec->rate_hz, rec->format.c_str(), rep.skipped_nonfinite, rep.skipped_zero_start,
            rep.skipped_malformed);
        gyrod::EvalRecording r;
        r.rate_hz = rec->rate_hz;
        for (const auto& s : rec->samples) r.gyro_rad_s.push_back(s.gyro_rad_s);
        recs.push_back(std::move(r));
    }
    gyrod::EvalOptions opt;
    opt.windows_s = windows;
    opt.methods = methods;
    opt.label_seconds = label_seconds;
    opt.prior_boots = prior_boots;
    opt.min_prior_boots = min_prior_boots;
    opt.drift_horizon_s = drift_horizon_s;
    std::optional<gyrod::CnnModel> cnn;
    for (const auto& m : methods)
        if ((m == "cnn" || m == "fused") && !cnn) {
            auto loaded = gyrod::load_weights(weights);
            if (!loaded.ok()) {
                std::fprintf(stderr, "gyro-eval: %s\n", loaded.error().message.c_str());
                return 2;
            }
            cnn = std::move(*loaded);
        }
    opt.cnn = cnn ? &*cnn : nullptr;
    auto res = gyrod::evaluate(recs, opt);
    if (!res.ok()) {
        std::fprintf(stderr, "gyro-eval: %s\n", res.error().message.c_str());
        return 2;
    }

    if (json_out) {
        nlohmann::json j;
        j["recordings"] = res->recordings;
        for (const auto& [proto, by_method] : res->protocols)
            for (const auto& [m, by_t] : by_method)
                for (const auto& [t, c] : by_t)
                    j["protocols"][proto][m][t] = {
                        {"rmse_mrad_s", c.rmse_mrad_s},
                        {"gamma_pct", c.gamma_pct},
                        {"equiv_s", c.equiv_s ? nlohmann::json(*c.equiv_s) : nlohmann::json()},
                        {"windows", c.windows},
                        {"drift_deg", c.drift_deg ? nlohmann::json(*c.drift_deg) : nlohmann::json()},
                        {"drift_windows", c.drift_windows}};
        std::puts(j.dump(1).c_str());
        return 0;
    }
    std::printf(
        "%zu recordings; label = %s; RMSE is the norm over three axes; drift = the angle the corrected "
        "rate integrates to over %g s after the window (RMS, deg)\n",
        res->recordings,
        sim_boots > 0 && !sim_label_mean ? "true bias (simulation)"
        : label_seconds > 0              ? ("mean of the first " + std::to_string(label_seconds) + " s").c_str()
                                         : "mean of the whole recording",
        drift_horizon_s);
    for (const char* proto : {"all", "power-up"}) {
        auto it = res->protocols.find(proto);
        if (it == res->protocols.end()) continue;
        std::printf("\nprotocol %s\n%-8s %6s %14s %9s %10s %8s %14s\n", proto, "method", "T [s]", "RMSE [mrad/s]",
                    "gamma [%]", "equiv [s]", "windows", "drift [deg]");
        for (const auto& m : methods) {
            for (double t : windows) {
                auto mit = it->second.find(m);
                if (mit == it->second.end()) continue;
                auto c = mit->second.find(gyrod::window_key(t));
                if (c == mit->second.end()) continue;
                char eq[32];
                if (c->second.equiv_s)
                    std::snprintf(eq, sizeof eq, "%.2f", *c->second.equiv_s);
                else
                    std::snprintf(eq, sizeof eq, "out of range");
                char drift[32] = "-";
                if (c->second.drift_deg) std::snprintf(drift, sizeof drift, "%.3f", *c->second.drift_deg);
                std::printf("%-8s %6g %14.4f %9.1f %10s %8zu %14s\n", m.c_str(), t, c->second.rmse_mrad_s,
                            c->second.gamma_pct, eq, c->second.windows, drift);
            }
        }
    }
    return 0;
}
