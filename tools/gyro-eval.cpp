// gyro-eval: scores bias estimators on recordings or simulated boots, as Table I.
#include <gyrod/version.h>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>

#include "drivers/csv_recording.h"
#include "drivers/sim_source.h"
#include "model/base/file.h"
#include "model/lab/evaluation.h"
#include "model/lab/figures.h"
#include "model/lab/sim_boots.h"
#include "model/lab/weights_file.h"
#include "tools/command_line.h"

namespace {
nlohmann::json table_json(const gyrod::EvalResult& res) {
    nlohmann::json j = nlohmann::json::object();
    for (const auto& [proto, by_method] : res.protocols)
        for (const auto& [m, by_t] : by_method)
            for (const auto& [t, c] : by_t) {
                auto& cell = j[proto][m][t];
                cell = {{"rmse_mrad_s", c.rmse_mrad_s},
                        {"gamma_pct", c.gamma_pct},
                        {"equiv_s", c.equiv_s ? nlohmann::json(*c.equiv_s) : nlohmann::json()},
                        {"windows", c.windows},
                        {"drift_deg", c.drift_deg ? nlohmann::json(*c.drift_deg) : nlohmann::json()},
                        {"drift_windows", c.drift_windows},
                        {"windows_without_still", c.windows_without_still},
                        {"within_1sigma", c.within_1sigma ? nlohmann::json(*c.within_1sigma) : nlohmann::json()},
                        {"within_3sigma", c.within_3sigma ? nlohmann::json(*c.within_3sigma) : nlohmann::json()}};
                if (c.worst_axis) {
                    cell["worst_axis"] = {{"recording", c.worst_axis->recording},
                                          {"axis", std::string(1, "xyz"[c.worst_axis->axis])},
                                          {"within_1sigma", c.worst_axis->within_1sigma},
                                          {"within_3sigma", c.worst_axis->within_3sigma}};
                    cell["others_within_1sigma"] = *c.others_within_1sigma;
                    cell["others_within_3sigma"] = *c.others_within_3sigma;
                }
            }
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
        std::printf("\n%sprotocol %s\n%-8s %6s %14s %9s %10s %8s %14s %12s %9s\n", title, proto, "method", "T [s]",
                    "RMSE [mrad/s]", "gamma [%]", "equiv [s]", "windows", "drift [deg]", "in 1/3 sigma", "no still");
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
                char cover[32] = "-";
                if (c->within_1sigma && c->within_3sigma)
                    std::snprintf(cover, sizeof cover, "%.2f/%.3f", *c->within_1sigma, *c->within_3sigma);
                std::printf("%-8s %6g %14.4f %9.1f %10s %8zu %14s %12s %9zu\n", m.c_str(), t, c->rmse_mrad_s,
                            c->gamma_pct, eq, c->windows, drift, cover, c->windows_without_still);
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
// Every option, with its default.
struct Args {
    std::vector<std::string> files;
    std::vector<double> windows = {1, 3, 6, 10};
    std::vector<std::string> methods = {"mean", "median", "huber", "kalman"};
    int sim_boots = 0, prior_boots = 0, min_prior_boots = 0;
    double sim_seconds = 120, label_seconds = 0, drift_horizon_s = 60;
    double bias_instability_rad_s = 0;  // every recording's B; 0 = the Calibrator's default floor
    double repeatability_rad_s = 0;     // with --prior-boots: the spread assumed at a second boot; 0 = gyrod's default
    std::string sim_options = "sim:", weights, plot_file;
    bool json_out = false, sim_label_mean = false, array = false, bias_instability_from_others = false;
    std::vector<std::string> convergence;
};

void add_args(gyrod::cli::App& app, Args& a) {
    a.weights = gyrod::data_file_beside_binary(GYROD_WEIGHTS_BESIDE, GYROD_WEIGHTS_INSTALLED);
    app.add_option("--weights", a.weights, "CNN weight file for the cnn and fused methods")->capture_default_str();
    app.add_flag("--sim-label-mean", a.sim_label_mean,
                 "score simulated boots against their long-window mean, not the truth");
    app.add_option("recordings", a.files, "CSV recordings (in boot order with --prior-boots)");
    app.add_option("--windows", a.windows, "window lengths T (s)")->delimiter(',')->capture_default_str();
    std::string methods_help = "estimators:";
    for (const gyrod::EvalMethod& m : gyrod::kEvalMethods)
        methods_help += " " + std::string(m.name) + " (" + std::string(m.what) + ")";
    app.add_option("--methods", a.methods, methods_help)->delimiter(',')->capture_default_str();
    app.add_option("--sim", a.sim_boots, "evaluate N simulated boots of one device instead of files");
    app.add_option("--sim-seconds", a.sim_seconds, "length of each simulated boot (s)")->capture_default_str();
    app.add_option("--sim-source", a.sim_options, "sim: URI of the simulated device (boot= is set per boot)")
        ->capture_default_str();
    app.add_option("--label-seconds", a.label_seconds, "label = mean of the first N s (default: whole recording)");
    app.add_option("--prior-boots", a.prior_boots, "prior for each boot from the K before it");
    app.add_option("--min-prior-boots", a.min_prior_boots, "score only boots with at least this many earlier ones");
    char assumed[32];
    std::snprintf(assumed, sizeof assumed, "%g", gyrod::EvalOptions{}.default_repeatability_rad_s);
    app.add_option("--repeatability", a.repeatability_rad_s,
                   "with --prior-boots: the turn-on bias spread assumed at a device's second boot, then learned, as "
                   "gyrod's --repeatability (rad/s; default " +
                       std::string(assumed) + ")")
        ->check(gyrod::cli::range(1e-6, 1.0));
    app.add_option("--drift-horizon", a.drift_horizon_s,
                   "heading drift: the corrected rate integrated this long after each window (s)")
        ->capture_default_str()
        ->check(gyrod::cli::range(0.0, 3600.0));
    app.add_option("--bias-instability", a.bias_instability_rad_s,
                   "the recordings' bias instability B, as gyrod's --bias-instability (rad/s)")
        ->check(gyrod::cli::range(0.0, 1.0));
    app.add_flag("--bias-instability-from-others", a.bias_instability_from_others,
                 "leave one recording out: each recording's B is the median of the other recordings' Allan fits, "
                 "as a device of the same kind would be told it");
    app.add_flag("--array", a.array,
                 "the recordings are simultaneous members of one array: score the virtual gyro (weighted members) "
                 "beside a single IMU");
    app.add_option("--plot", a.plot_file, "also draw RMSE and heading drift against T (log-log) into this SVG file");
    app.add_option("--convergence", a.convergence,
                   "FILE RECORDING: draw the bias gyrod serves +/- sigma over RECORDING, still spans shaded, into "
                   "the SVG FILE, and exit")
        ->expected(2);
    app.add_flag("--json", a.json_out, "one JSON object");
}

// What the options allow together; "" when they do.
std::string check_args(const Args& a) {
    for (const std::string* svg : {&a.plot_file, a.convergence.empty() ? nullptr : &a.convergence[0]})
        if (svg && !svg->empty() && (svg->size() < 4 || svg->substr(svg->size() - 4) != ".svg"))
            return *svg + ": figures are SVG (name it .svg; rsvg-convert makes a PNG)";
    if (a.array && a.convergence.empty() && (a.files.size() < 2 || a.sim_boots > 0))
        return "--array takes two or more recordings (and no --sim)";
    if (a.repeatability_rad_s > 0 && a.prior_boots <= 0)
        return "--repeatability takes --prior-boots: without a history no spread is assumed";
    if (a.bias_instability_from_others &&
        (a.files.size() < 2 || a.sim_boots > 0 || a.array || a.bias_instability_rad_s > 0))
        return "--bias-instability-from-others takes two or more recordings (and no --sim, --array or "
               "--bias-instability)";
    return "";
}

// Simulated boots of one device, scored against their truth (model/lab/sim_boots.h).
gyrod::Status add_simulated_boots(const Args& a, std::vector<gyrod::EvalRecording>& recs) {
    if (a.sim_boots <= 0) return gyrod::Ok{};
    auto uri = gyrod::SourceUri::parse(a.sim_options);
    if (!uri.ok()) return uri.error();
    auto cfg = gyrod::sim_config_from_uri(*uri, nullptr);
    if (!cfg.ok()) return cfg.error();
    for (auto& r : gyrod::simulate_boots(*cfg, a.sim_boots, a.sim_seconds)) {
        if (a.sim_label_mean) r.label_rad_s.reset();
        recs.push_back(std::move(r));
    }
    return gyrod::Ok{};
}

gyrod::Status add_recordings(const Args& a, std::vector<gyrod::EvalRecording>& recs) {
    for (const auto& f : a.files) {
        auto rec = gyrod::read_csv_recording(f);
        if (!rec.ok()) return rec.error();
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
    return gyrod::Ok{};
}

// The scores: one IMU's, and with --array the virtual gyro's on the same aligned samples.
struct Scores {
    std::optional<gyrod::CnnModel> cnn;
    std::optional<gyrod::ArrayAlignment> aligned;
    std::optional<gyrod::EvalResult> single, virtual_gyro;
};

gyrod::Status score(const Args& a, const std::vector<gyrod::EvalRecording>& recs, Scores& out) {
    gyrod::EvalOptions opt;
    opt.windows_s = a.windows;
    opt.methods = a.methods;
    opt.label_seconds = a.label_seconds;
    opt.prior_boots = a.prior_boots;
    opt.min_prior_boots = a.min_prior_boots;
    if (a.repeatability_rad_s > 0) opt.default_repeatability_rad_s = a.repeatability_rad_s;
    opt.drift_horizon_s = a.drift_horizon_s;
    for (const auto& m : a.methods)
        if (const auto* known = gyrod::find_eval_method(m); known && known->needs_cnn && !out.cnn) {
            auto loaded = gyrod::load_weights(a.weights);
            if (!loaded.ok()) return loaded.error();
            out.cnn = std::move(*loaded);
        }
    opt.cnn = out.cnn ? &*out.cnn : nullptr;
    if (a.array) {
        auto aligned = gyrod::align_array(recs);
        if (!aligned.ok()) return aligned.error();
        out.aligned = std::move(*aligned);
    }
    auto res = out.aligned ? gyrod::evaluate(out.aligned->members, opt) : gyrod::evaluate(recs, opt);
    if (!res.ok()) return res.error();
    out.single = std::move(*res);
    if (!out.aligned) return gyrod::Ok{};
    auto v = gyrod::evaluate_array(*out.aligned, opt);
    if (!v.ok()) return v.error();
    out.virtual_gyro = std::move(*v);
    return gyrod::Ok{};
}

// With --array, "protocols" is the virtual gyro's; "array" adds its members and the single IMU's table.
nlohmann::json times_json(const gyrod::EvalResult& res) {
    nlohmann::json j = nlohmann::json::object();
    for (const auto& [method, t] : res.time_to_calibrated)
        j[method] = {{"mean_s", t.calibrated ? nlohmann::json(t.mean_s) : nlohmann::json()},
                     {"max_s", t.calibrated ? nlohmann::json(t.max_s) : nlohmann::json()},
                     {"boots", t.boots},
                     {"calibrated", t.calibrated}};
    return j;
}

void print_json(const Scores& sc) {
    nlohmann::json j;
    j["recordings"] = sc.single->recordings;
    j["protocols"] = table_json(sc.virtual_gyro ? *sc.virtual_gyro : *sc.single);
    j["time_to_calibrated"] = times_json(*sc.single);
    if (sc.aligned)
        j["array"] = {{"members", sc.aligned->members.size()},
                      {"weights", sc.aligned->weights},
                      {"rate_hz", sc.aligned->rate_hz},
                      {"single", table_json(*sc.single)}};
    std::puts(j.dump(1).c_str());
}

gyrod::Status write_plot(const Args& a, const Scores& sc) {
    const std::string title = sc.aligned ? "Bias RMSE and heading drift: one IMU and the array (" +
                                               std::to_string(sc.aligned->members.size()) + " recordings)"
                                         : "Bias RMSE and heading drift against the window (" +
                                               std::to_string(sc.single->recordings) + " recordings)";
    const auto fig = gyrod::rmse_figure(*sc.single, sc.virtual_gyro ? &*sc.virtual_gyro : nullptr,
                                        sc.aligned ? sc.aligned->members.size() : 0, a.methods, a.windows, title);
    if (auto st = gyrod::write_file_atomic(a.plot_file, gyrod::render_svg(fig)); !st.ok()) return st;
    std::fprintf(stderr, "gyro-eval: wrote %s\n", a.plot_file.c_str());
    return gyrod::Ok{};
}

void print_array_tables(const Args& a, const Scores& sc) {
    std::printf("array of %zu members at %.1f Hz, weights", sc.aligned->members.size(), sc.aligned->rate_hz);
    for (double w : sc.aligned->weights) std::printf(" %.3f", w);
    std::printf("; the virtual gyro's label is the members' labels with the same weights\n");
    print_table(*sc.single, a.methods, a.windows, "single IMU, ");
    print_table(*sc.virtual_gyro, a.methods, a.windows, "virtual gyro of the array, ");
    std::printf("\narray / single IMU (protocol all):\n%-8s %6s %12s %12s\n", "method", "T [s]", "RMSE ratio",
                "drift ratio");
    for (const auto& m : a.methods)
        for (double t : a.windows) {
            const auto* one = cell_of(*sc.single, "all", m, t);
            const auto* arr = cell_of(*sc.virtual_gyro, "all", m, t);
            if (!one || !arr || one->rmse_mrad_s <= 0) continue;
            char drift[32] = "-";
            if (one->drift_deg && arr->drift_deg && *one->drift_deg > 0)
                std::snprintf(drift, sizeof drift, "%.3f", *arr->drift_deg / *one->drift_deg);
            std::printf("%-8s %6g %12.3f %12s\n", m.c_str(), t, arr->rmse_mrad_s / one->rmse_mrad_s, drift);
        }
}

gyrod::Status print_text(const Args& a, const Scores& sc) {
    std::printf(
        "%zu recordings; label = %s; RMSE is the norm over three axes; drift = the angle the corrected "
        "rate integrates to over %g s after the window (RMS, deg)\n",
        sc.single->recordings,
        a.sim_boots > 0 && !a.sim_label_mean ? "true bias (simulation)"
        : a.label_seconds > 0                ? ("mean of the first " + std::to_string(a.label_seconds) + " s").c_str()
                                             : "mean of the whole recording",
        a.drift_horizon_s);
    if (!a.plot_file.empty())
        if (auto st = write_plot(a, sc); !st.ok()) return st;
    if (sc.aligned)
        print_array_tables(a, sc);
    else
        print_table(*sc.single, a.methods, a.windows, "");
    for (const auto& [method, t] : sc.single->time_to_calibrated)
        std::printf("%s: calibrated %zu of %zu boots, %.3f s after power-up on average, %.3f s at most\n",
                    method.c_str(), t.calibrated, t.boots, t.mean_s, t.max_s);
    return gyrod::Ok{};
}

// Each recording's B: given, or (leave one out) from the other recordings.
void set_bias_instability(const Args& a, std::vector<gyrod::EvalRecording>& recs) {
    if (a.bias_instability_rad_s > 0)
        for (auto& r : recs) r.bias_instability_rad_s = a.bias_instability_rad_s;
    if (!a.bias_instability_from_others) return;
    const std::vector<double> b = gyrod::bias_instability_from_the_others(recs);
    for (size_t i = 0; i < recs.size(); ++i) {
        recs[i].bias_instability_rad_s = b[i];
        std::fprintf(stderr, "gyro-eval: %s: B from the other %zu recordings: %.3g rad/s\n", a.files[i].c_str(),
                     recs.size() - 1, b[i]);
    }
}

int fail(const std::string& message) {
    std::fprintf(stderr, "gyro-eval: %s\n", message.c_str());
    return 2;
}
}  // namespace

int main(int argc, char** argv) {
    gyrod::cli::App app{"gyro-eval - bias RMSE vs window length (seed paper Table I form)"};
    app.set_version_flag("--version", std::string("gyro-eval ") + GYROD_VERSION_FULL);
    Args a;
    add_args(app, a);
    if (const gyrod::cli::Parsed parsed = app.parse(argc, argv); parsed.stop) return parsed.exit_code;
    if (const std::string bad = check_args(a); !bad.empty()) return fail(bad);
    if (!a.convergence.empty()) return draw_convergence(a.convergence[0], a.convergence[1], a.weights);
    std::vector<gyrod::EvalRecording> recs;
    if (auto st = add_simulated_boots(a, recs); !st.ok()) return fail(st.error().message);
    if (auto st = add_recordings(a, recs); !st.ok()) return fail(st.error().message);
    set_bias_instability(a, recs);
    Scores sc;
    if (auto st = score(a, recs, sc); !st.ok()) return fail(st.error().message);
    if (a.json_out) {
        print_json(sc);
        return 0;
    }
    if (auto st = print_text(a, sc); !st.ok()) return fail(st.error().message);
    return 0;
}
