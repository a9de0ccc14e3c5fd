// gyrod: the IMU bias daemon. Parses the command line, then hands over to Daemon.
#include <CLI/CLI.hpp>
#include <cstdio>

#include "daemon/daemon.h"
#include "daemon/log.h"
#include "daemon/protocol.h"

int main(int argc, char** argv) {
    gyrod::DaemonOptions opt;
    CLI::App app{"gyrod - IMU gyro bias calibration daemon"};
    app.set_version_flag("--version", std::string("gyrod ") + gyrod::kRelease);
    std::vector<std::string> sources;
    bool verbose = false;
    app.add_option("--source", sources, "source URI, repeatable (sim:, file:PATH)")->expected(1);
    app.add_option("--socket", opt.server.socket_path, "Unix socket path")->capture_default_str();
    app.add_option("--state-dir", opt.state.state_dir, "directory of per-device state files")->capture_default_str();
    app.add_option("--calib-window", opt.calibrator.calib_window_s, "still seconds for the first estimate")
        ->check(CLI::Range(0.1, 600.0))
        ->capture_default_str();
    app.add_option("--max-clients", opt.server.max_clients, "maximum clients")->check(CLI::Range(1, 4096))->capture_default_str();
    app.add_option("--noise-density", opt.gyro_noise_density_rad_s_sqrt_hz,
                   "gyro white noise density N, rad/s/sqrt(Hz) (0: from source, history or learned)")
        ->check(CLI::Range(0.0, 1.0));
    app.add_option("--bias-instability", opt.calibrator.bias_instability_rad_s, "gyro bias instability B, rad/s")
        ->check(CLI::Range(0.0, 1.0));
    app.add_option("--rrw", opt.calibrator.rrw_rad_s_sqrt_s, "gyro rate random walk K, rad/s/sqrt(s)")
        ->check(CLI::Range(0.0, 1.0));
    app.add_option("--max-bias", opt.calibrator.max_abs_bias_rad_s, "reject bias estimates beyond this, rad/s")
        ->check(CLI::Range(1e-4, 10.0))
        ->capture_default_str();
    app.add_option("--repeatability", opt.state.default_repeatability_rad_s,
                   "turn-on bias repeatability assumed until the device's history tells, rad/s")
        ->check(CLI::Range(1e-6, 1.0))
        ->capture_default_str();
    app.add_option("--state-write-interval", opt.state.min_write_interval_s,
                   "least time between steady-state writes of the state file, s")
        ->check(CLI::Range(0.0, 86400.0))
        ->capture_default_str();
    bool no_cnn = false;
    app.add_option("--weights", opt.cnn_weights, "CNN weight file (default: the installed one)");
    app.add_flag("--no-cnn", no_cnn, "classical estimator only");
    app.add_flag("-v,--verbose", verbose, "debug logging");
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }
    gyrod::set_log_verbose(verbose);
    opt.use_cnn = !no_cnn;
    if (!sources.empty()) opt.sources = sources;
    gyrod::Daemon daemon(opt);
    if (auto st = daemon.setup(); !st.ok()) {
        GYROD_LOG_ERROR("startup failed: %s", st.error().message.c_str());
        return 1;
    }
    return daemon.run();
}
