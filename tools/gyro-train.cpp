// gyro-train: trains the bias CNN on simulated boots plus real still
// recordings, and writes a versioned weight file. --loo scores it
// leave-one-recording-out on the real recordings instead.
#include <gyrod/version.h>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>

#include "drivers/csv_recording.h"
#include "model/estimators.h"
#include "model/lab/cnn_train.h"
#include "model/lab/weights_file.h"
#include "tools/command_line.h"

namespace {
struct Real {
    std::string name;
    std::vector<gyrod::Vec3> gyro;
    double rate_hz;
};

std::vector<gyrod::TrainSample> dataset(const gyrod::CnnArch& arch, const gyrod::SimDataOptions& sim,
                                        const std::vector<Real>& real, const gyrod::RealDataOptions& ro, int skip) {
    std::vector<gyrod::TrainSample> data;
    gyrod::build_sim_dataset(arch, sim, data);
    for (size_t i = 0; i < real.size(); ++i) {
        if (int(i) == skip) continue;
        gyrod::build_real_dataset(arch, {real[i].gyro}, real[i].rate_hz, ro, data);
    }
    return data;
}
struct Args {
    std::string out = "model/weights/gyrod-cnn.json";
    std::vector<std::string> real_files;
    gyrod::SimDataOptions sim;
    gyrod::RealDataOptions ro;
    gyrod::TrainOptions to;
    bool loo = false, quiet = false;
    long long seed = 1;
};

void add_args(gyrod::cli::App& app, Args& a) {
    app.add_option("-o,--out", a.out, "weight file to write")->capture_default_str();
    app.add_option("--real", a.real_files, "real still recordings (CSV), labelled by their whole-record mean");
    app.add_option("--sim-windows", a.sim.windows, "simulated training windows")->capture_default_str();
    app.add_option("--real-copies", a.ro.copies, "augmented copies of each real window")->capture_default_str();
    app.add_option("--transient-share", a.sim.transient_probability,
                   "share of simulated boots with a power-on transient")
        ->check(gyrod::cli::range(0.0, 1.0))
        ->capture_default_str();
    app.add_option("--epochs", a.to.epochs, "maximum epochs")->capture_default_str();
    app.add_option("--patience", a.to.patience, "early-stopping patience (epochs)")->capture_default_str();
    app.add_option("--batch", a.to.batch, "minibatch size")->capture_default_str();
    app.add_option("--lr", a.to.lr, "Adam step size")->capture_default_str();
    app.add_option("--threads", a.to.threads, "gradient threads")->capture_default_str();
    app.add_option("--seed", a.seed, "seed of data, split and initialisation")->capture_default_str();
    app.add_flag("--loo", a.loo, "leave-one-recording-out evaluation on --real instead of writing weights");
    app.add_flag("-q,--quiet", a.quiet, "no per-epoch lines");
}

// One seed steers everything, each part from its own offset.
void seed_and_report(Args& a) {
    a.sim.seed = uint64_t(a.seed);
    a.ro.seed = uint64_t(a.seed) + 1000;
    a.to.seed = uint64_t(a.seed) + 2000;
    if (!a.quiet)
        a.to.on_epoch = [](int e, double tl, double vl, double vr) {
            std::fprintf(stderr, "epoch %3d  train loss %.4f  val loss %.4f  val RMSE %.4f mrad/s\n", e + 1, tl, vl,
                         vr);
        };
}

gyrod::Result<std::vector<Real>> read_real(const std::vector<std::string>& files) {
    std::vector<Real> real;
    for (const auto& f : files) {
        auto rec = gyrod::read_csv_recording(f);
        if (!rec.ok()) return rec.error();
        Real r{std::filesystem::path(f).filename().string(), {}, rec->rate_hz};
        for (const auto& s : rec->samples) r.gyro.push_back(s.gyro_rad_s);
        real.push_back(std::move(r));
    }
    return real;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Each recording held out in turn: trained on the rest, scored on it against the window mean.
void leave_one_out(const Args& a, const std::vector<Real>& real, std::chrono::steady_clock::time_point t0) {
    const gyrod::CnnArch arch;
    const std::vector<double> Ts = {1, 3, 6, 10};
    std::vector<double> se_cnn(Ts.size(), 0), se_mean(Ts.size(), 0);
    std::vector<size_t> count(Ts.size(), 0);
    for (size_t held = 0; held < real.size(); ++held) {
        auto data = dataset(arch, a.sim, real, a.ro, int(held));
        gyrod::CnnParams p;
        p.arch = arch;
        p.init_random(uint64_t(a.seed));
        auto rep = gyrod::train_cnn(p, data, a.to);
        gyrod::CnnModel model(p, {});
        const auto& g = real[held].gyro;
        const gyrod::Vec3 label = gyrod::estimate_mean(g).bias_rad_s;
        for (size_t k = 0; k < Ts.size(); ++k) {
            const size_t n = size_t(Ts[k] * real[held].rate_hz);
            for (size_t s = 0; s + n <= g.size(); s += n) {
                std::span<const gyrod::Vec3> w(g.data() + s, n);
                gyrod::WindowEstimate e;
                if (!model.estimate(w, real[held].rate_hz, e)) continue;
                se_cnn[k] += (e.bias_rad_s - label).squaredNorm();
                se_mean[k] += (gyrod::estimate_mean(w).bias_rad_s - label).squaredNorm();
                ++count[k];
            }
        }
        std::fprintf(stderr, "held out %s: %d epochs, val RMSE %.4f (mean %.4f) mrad/s\n", real[held].name.c_str(),
                     rep.epochs_run, rep.val_rmse_mrad_s, rep.val_mean_rmse_mrad_s);
    }
    std::printf("leave-one-recording-out over %zu recordings (protocol all, label = whole-record mean)\n", real.size());
    std::printf("%6s %16s %16s %9s %8s\n", "T [s]", "CNN [mrad/s]", "mean [mrad/s]", "ratio", "windows");
    for (size_t k = 0; k < Ts.size(); ++k) {
        const double c = std::sqrt(se_cnn[k] / double(count[k])) * 1e3,
                     m = std::sqrt(se_mean[k] / double(count[k])) * 1e3;
        std::printf("%6g %16.4f %16.4f %9.4f %8zu\n", Ts[k], c, m, c / m, count[k]);
    }
    std::fprintf(stderr, "gyro-train: %.0f s\n", seconds_since(t0));
}

// What the weight file says of its training, so a figure can be traced to its data.
gyrod::CnnMetadata metadata(const Args& a, const gyrod::TrainReport& rep, size_t real_count,
                            const std::string& command) {
    gyrod::CnnMetadata meta;
    meta.training_command = command;
    meta.seed = uint64_t(a.seed);
    meta.windows_s = a.sim.windows_s;
    const auto& sim = a.sim;
    meta.data_description = std::to_string(sim.windows) + " simulated boots (N " + std::to_string(sim.arw_min) + ".." +
                            std::to_string(sim.arw_max) + " rad/s/sqrt(Hz), B " + std::to_string(sim.bi_min) + ".." +
                            std::to_string(sim.bi_max) + " rad/s, 50..400 Hz, " +
                            std::to_string(int(sim.disturbance.probability * 100)) +
                            "% with a tap, bump or vibration, " + std::to_string(int(sim.transient_probability * 100)) +
                            "% with a power-on transient up to " + std::to_string(int(sim.transient_sigmas_max)) +
                            " sigma of a 1 s mean, tau 0.1..1 s) + " + std::to_string(real_count) +
                            " real still recordings x " + std::to_string(a.ro.copies) + " augmented copies";
    meta.val_rmse_mrad_s = rep.val_rmse_mrad_s;
    meta.val_mean_rmse_mrad_s = rep.val_mean_rmse_mrad_s;
    const std::time_t now = std::time(nullptr);
    char date[32];
    std::strftime(date, sizeof date, "%Y-%m-%d", std::gmtime(&now));
    meta.created = date;
    return meta;
}

int train_and_save(const Args& a, const std::vector<Real>& real, const std::string& command,
                   std::chrono::steady_clock::time_point t0) {
    const gyrod::CnnArch arch;
    auto data = dataset(arch, a.sim, real, a.ro, -1);
    std::fprintf(stderr, "gyro-train: %zu windows (%d simulated, rest from %zu real recordings x %d copies)\n",
                 data.size(), a.sim.windows, real.size(), a.ro.copies);
    gyrod::CnnParams p;
    p.arch = arch;
    p.init_random(uint64_t(a.seed));
    const auto rep = gyrod::train_cnn(p, data, a.to);
    gyrod::CnnModel model(p, metadata(a, rep, real.size(), command));
    if (auto st = gyrod::save_weights(a.out, model); !st.ok()) {
        std::fprintf(stderr, "gyro-train: %s\n", st.error().message.c_str());
        return 1;
    }
    std::printf("wrote %s: %zu parameters, %d epochs, validation RMSE %.4f mrad/s (mean %.4f) in %.0f s\n",
                a.out.c_str(), p.count(), rep.epochs_run, rep.val_rmse_mrad_s, rep.val_mean_rmse_mrad_s,
                seconds_since(t0));
    return 0;
}
}  // namespace

int main(int argc, char** argv) {
    gyrod::cli::App app{"gyro-train - train the gyrod bias CNN"};
    app.set_version_flag("--version", std::string("gyro-train ") + GYROD_VERSION_FULL);
    Args a;
    add_args(app, a);
    if (const gyrod::cli::Parsed parsed = app.parse(argc, argv); parsed.stop) return parsed.exit_code;
    seed_and_report(a);
    auto real = read_real(a.real_files);
    if (!real.ok()) {
        std::fprintf(stderr, "gyro-train: %s\n", real.error().message.c_str());
        return 2;
    }
    const auto t0 = std::chrono::steady_clock::now();
    if (!a.loo) {
        std::string command = "gyro-train";
        for (int i = 1; i < argc; ++i) command += std::string(" ") + argv[i];
        return train_and_save(a, *real, command, t0);
    }
    if (real->size() < 2) {
        std::fprintf(stderr, "gyro-train: --loo needs at least two --real recordings\n");
        return 2;
    }
    leave_one_out(a, *real, t0);
    return 0;
}
