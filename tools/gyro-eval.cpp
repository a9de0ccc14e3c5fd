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
#include "model/lab/figures.h"
#include "model/lab/weights_file.h"

namespace {
nlohmann::json table_json(const gyrod::EvalResult& res) {
    nlohmann::json j = nlohmann::json::object();
    for (const auto& [proto, by_method] : res.protocols)
        for (const auto& [m, by_t] : by_method)
            for (const auto& [t, c] : by_t)
                j[proto][m][t] = {{"rmse_mrad_s", c.rmse_mrad_s},
                                  {"gamma_pct", c.gamma_pct},
                                  {"equiv_s", c.equiv_s ? nlohmann::json(*c.equiv_s) : nlohmann::json()},
                                  {"windows", c.windows},
                                  {"drift_deg", c.drift_deg ? nlohmann::json(*c.drift_deg) : nlohmann::json()},
                                  {"drift_windows", c.drift_windows}};
    return j;
}

const gyrod::EvalCell* cell_of(const gyrod::EvalResult& res, const char* proto, const std::string& method, double t) {
    auto p = res.protocols.find(proto);
    if (p == res.protocols.end()) return nullptr;
    auto m = p->second.find(method);
    if (m == p->second.end()) return nullptr;
    auto c = m->second.find(gyrod::window_key(t));
    return c == m->second.end() ? nullptr : &c->second;
}

void print_table(const gyrod::EvalResult& res, const std::vector<std::string>& methods,
                 const std::vector<double>& windows, const char* title) {
    for (const char* proto : {"all", "power-up"}) {
        if (!res.protocols.count(proto)) continue;
        std::printf("\n%sprotocol %s\n%-8s %6s %14s %9s %10s %8s %14s\n", title, proto, "method", "T [s]",
                    "RMSE [mrad/s]", "gamma [%]", "equiv [s]", "windows", "drift [deg]");
        for (const auto& m : methods)
            for (double t : windows) {
                const gyrod::EvalCell* c = cell_of(res, proto, m, t);
                if (!c) continue;
                char eq[32];
                if (c->equiv_s)
                    std::snprintf(eq, sizeof eq, "%.2f", *c->equiv_s);
                else
                    std::snprintf(eq, sizeof eq, "out of range");
                char drift[32] = "-";
                if (c->drift_deg) std::snprintf(drift, sizeof drift, "%.3f", *c->drift_deg);
                std::printf("%-8s %6g %14.4f %9.1f %10s %8zu %14s\n", m.c_str(), t, c->rmse_mrad_s, c->gamma_pct, eq,
                            c->windows, drift);
            }
    }
}

// The served bias over one recording, as gyrod would calibrate it (the CNN if its weights load).
int draw_convergence(const std::string& svg, const std::string& recording, const std::string& weights) {
    auto rec = gyrod::read_csv_recording(recording);
    if (!rec.ok()) {
        std::fprintf(stderr, "gyro-eval: %s\n", rec.error().message.c_str());
        return 2;
    }
    std::vector<gyrod::ImuSample> samples(rec->samples.begin(), rec->samples.end());
    std::optional<gyrod::CnnModel> cnn;
    if (auto loaded = gyrod::load_weights(weights); loaded.ok())
        cnn = std::move(*loaded);
    else
        std::fprintf(stderr, "gyro-eval: %s; the classical estimator only\n", loaded.error().message.c_str());
    const auto trace =
        gyrod::trace_calibration(samples, rec->rate_hz, gyrod::CalibratorOptions{}, cnn ? &*cnn : nullptr);
    gyrod::Vec3 mean = gyrod::Vec3::Zero();
    size_t still = 0;
    for (size_t i = 0; i < samples.size(); ++i)
        if (trace.still[i]) {
            mean += samples[i].gyro_rad_s;
            ++still;
        }
    std::optional<gyrod::Vec3> label;
    if (still > 0) label = mean / double(still);  // the mean of every still sample
    const std::string name = recording.substr(recording.find_last_of('/') + 1);
    const auto fig = gyrod::convergence_figure(trace, label, "The bias gyrod serves over " + name);
    if (auto st = gyrod::write_file_atomic(svg, gyrod::render_svg(fig)); !st.ok()) {
        std::fprintf(stderr, "gyro-eval: %s\n", st.error().message.c_str());
        return 2;
    }
    std::fprintf(stderr, "gyro-eval: wrote %s (%zu samples, %zu still)\n", svg.c_str(), samples.size(), still);
    return 0;
}
}  // namespace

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
    bool array = false;
    app.add_flag("--array", array,
                 "the recordings are simultaneous members of one array: score the virtual gyro (weighted members) "
                 "beside a single IMU");
    std::string plot_file;
    app.add_option("--plot", plot_file, "also draw RMSE and heading drift against T (log-log) into this SVG file");
    std::vector<std::string> convergence;
    app.add_option("--convergence", convergence,
                   "FILE RECORDING: draw the bias gyrod serves +/- sigma over RECORDING, still spans shaded, into "
                   "the SVG FILE, and exit")
        ->expected(2);
    app.add_flag("--json", json_out, "one JSON object");
    CLI11_PARSE(app, argc, argv);
    for (const std::string* svg : {&plot_file, convergence.empty() ? nullptr : &convergence[0]})
        if (svg && !svg->empty() && (svg->size() < 4 || svg->substr(svg->size() - 4) != ".svg")) {
            std::fprintf(stderr, "gyro-eval: %s: figures are SVG (name it .svg; rsvg-convert makes a PNG)\n",
                         svg->c_str());
            return 2;
        }
    if (!convergence.empty()) return draw_convergence(convergence[0], convergence[1], weights);
    if (array && (files.size() < 2 || sim_boots > 0)) {
        std::fprintf(stderr, "gyro-eval: --array takes two or more recordings (and no --sim)\n");
        return 2;
    }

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
    // An array is scored on its members as aligned; the single IMU beside it on the same samples.
    std::optional<gyrod::ArrayAlignment> aligned;
    if (array) {
        auto a = gyrod::align_array(recs);
        if (!a.ok()) {
            std::fprintf(stderr, "gyro-eval: %s\n", a.error().message.c_str());
            return 2;
        }
        aligned = std::move(*a);
    }
    auto res = aligned ? gyrod::evaluate(aligned->members, opt) : gyrod::evaluate(recs, opt);
    if (!res.ok()) {
        std::fprintf(stderr, "gyro-eval: %s\n", res.error().message.c_str());
        return 2;
    }
    std::optional<gyrod::EvalResult> virtual_res;
    if (aligned) {
        auto v = gyrod::evaluate_array(*aligned, opt);
        if (!v.ok()) {
            std::fprintf(stderr, "gyro-eval: %s\n", v.error().message.c_str());
            return 2;
        }
        virtual_res = std::move(*v);
    }

    if (json_out) {
        // With --array, "protocols" is the virtual gyro's; "array" adds its members and the single IMU's table.
        nlohmann::json j;
        j["recordings"] = res->recordings;
        j["protocols"] = table_json(virtual_res ? *virtual_res : *res);
        if (aligned)
            j["array"] = {{"members", aligned->members.size()},
                          {"weights", aligned->weights},
                          {"rate_hz", aligned->rate_hz},
                          {"single", table_json(*res)}};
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
    if (!plot_file.empty()) {
        const std::string title = aligned ? "Bias RMSE and heading drift: one IMU and the array (" +
                                                std::to_string(aligned->members.size()) + " recordings)"
                                          : "Bias RMSE and heading drift against the window (" +
                                                std::to_string(res->recordings) + " recordings)";
        const auto fig = gyrod::rmse_figure(*res, virtual_res ? &*virtual_res : nullptr,
                                            aligned ? aligned->members.size() : 0, methods, windows, title);
        if (auto st = gyrod::write_file_atomic(plot_file, gyrod::render_svg(fig)); !st.ok()) {
            std::fprintf(stderr, "gyro-eval: %s\n", st.error().message.c_str());
            return 2;
        }
        std::fprintf(stderr, "gyro-eval: wrote %s\n", plot_file.c_str());
    }
    if (!aligned) {
        print_table(*res, methods, windows, "");
        return 0;
    }
    std::printf("array of %zu members at %.1f Hz, weights", aligned->members.size(), aligned->rate_hz);
    for (double w : aligned->weights) std::printf(" %.3f", w);
    std::printf("; the virtual gyro's label is the members' labels with the same weights\n");
    print_table(*res, methods, windows, "single IMU, ");
    print_table(*virtual_res, methods, windows, "virtual gyro of the array, ");
    std::printf("\narray / single IMU (all windows):\n%-8s %6s %12s %12s\n", "method", "T [s]", "RMSE ratio",
                "drift ratio");
    for (const auto& m : methods)
        for (double t : windows) {
            const auto* one = cell_of(*res, "all", m, t);
            const auto* arr = cell_of(*virtual_res, "all", m, t);
            if (!one || !arr || one->rmse_mrad_s <= 0) continue;
            char drift[32] = "-";
            if (one->drift_deg && arr->drift_deg && *one->drift_deg > 0)
                std::snprintf(drift, sizeof drift, "%.3f", *arr->drift_deg / *one->drift_deg);
            std::printf("%-8s %6g %12.3f %12s\n", m.c_str(), t, arr->rmse_mrad_s / one->rmse_mrad_s, drift);
        }
    return 0;
}
