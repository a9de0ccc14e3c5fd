// gyrod: the IMU bias daemon. Options come from an optional config file
// (key = value, keys as the long flags) and the command line, which wins.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <fstream>

#include "daemon/daemon.h"
#include "daemon/log.h"
#include "daemon/protocol.h"

namespace {

struct Flags {
    std::vector<std::string> sources;
    bool verbose = false, no_cnn = false, print_config = false;
    std::string config;
};

// Every option, with its range check; used for the config file too.
void add_options(CLI::App& app, gyrod::DaemonOptions& opt, Flags& f) {
    app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
    app.add_option("--source", f.sources, "source URI, repeatable (sim:, file:PATH)")
        ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
    app.add_option("--socket", opt.server.socket_path, "Unix socket path")->capture_default_str();
    app.add_option("--socket-group", opt.server.socket_group, "group owning the socket");
    app.add_option("--state-dir", opt.state.state_dir, "directory of per-device state files")->capture_default_str();
    app.add_option("--calib-window", opt.calibrator.calib_window_s, "still seconds for the first estimate")
        ->check(CLI::Range(0.1, 600.0))
        ->capture_default_str();
    app.add_option("--max-clients", opt.server.max_clients, "maximum clients")
        ->check(CLI::Range(1, 4096))
        ->capture_default_str();
    app.add_option("--client-queue", opt.server.client_queue_s, "per-client queue, seconds of data")
        ->check(CLI::Range(0.05, 60.0))
        ->capture_default_str();
    app.add_option("--client-stall-timeout", opt.server.client_stall_timeout_s,
                   "disconnect a client whose queue stays full this long, s")
        ->check(CLI::Range(0.1, 3600.0))
        ->capture_default_str();
    app.add_option("--noise-density", opt.gyro_noise_density_rad_s_sqrt_hz,
                   "gyro white noise density N, rad/s/sqrt(Hz) (0: from source, history or learned)")
        ->check(CLI::Range(0.0, 1.0))
        ->capture_default_str();
    app.add_option("--bias-instability", opt.calibrator.bias_instability_rad_s, "gyro bias instability B, rad/s")
        ->check(CLI::Range(0.0, 1.0))
        ->capture_default_str();
    app.add_option("--rrw", opt.calibrator.rrw_rad_s_sqrt_s, "gyro rate random walk K, rad/s/sqrt(s)")
        ->check(CLI::Range(0.0, 1.0))
        ->capture_default_str();
    app.add_option("--max-bias", opt.calibrator.max_abs_bias_rad_s, "reject bias estimates beyond this, rad/s")
        ->check(CLI::Range(1e-4, 10.0))
        ->capture_default_str();
    app.add_option("--target-sigma", opt.calibrator.target_sigma_rad_s, "refining stops below this sigma, rad/s")
        ->check(CLI::Range(1e-7, 1.0))
        ->capture_default_str();
    app.add_option("--repeatability", opt.state.default_repeatability_rad_s,
                   "turn-on bias repeatability assumed until the device's history tells, rad/s")
        ->check(CLI::Range(1e-6, 1.0))
        ->capture_default_str();
    app.add_option("--state-write-interval", opt.state.min_write_interval_s,
                   "least time between steady-state writes of the state file, s")
        ->check(CLI::Range(0.0, 86400.0))
        ->capture_default_str();
    app.add_option("--state-retry-interval", opt.state.write_retry_interval_s,
                   "retry a failed state write this often, s")
        ->check(CLI::Range(0.1, 3600.0))
        ->capture_default_str();
    app.add_option("--history-boots", opt.state.history_boots, "boots remembered per device")
        ->check(CLI::Range(1, 1000))
        ->capture_default_str();
    app.add_option("--no-data-timeout", opt.no_data_timeout_s, "no samples this long is state no-data, s")
        ->check(CLI::Range(0.01, 3600.0))
        ->capture_default_str();
    app.add_option("--rt-priority", opt.rt_priority, "SCHED_FIFO priority and mlockall (0: off)")
        ->check(CLI::Range(0, 99))
        ->capture_default_str();
    app.add_option("--gpio-led", opt.gpio.led, "status LED line: CHIP:OFFSET or a line name, '!' for active-low");
    app.add_option("--gpio-button", opt.gpio.button, "recalibrate button line");
    app.add_option("--gpio-stationary", opt.gpio.stationary, "'platform is stationary' input line");
    app.add_option("--gpio-debounce", opt.gpio.debounce_s, "button debounce, s")
        ->check(CLI::Range(0.0, 2.0))
        ->capture_default_str();
    app.add_flag("--gpio-required", opt.gpio.required, "fail at startup when a configured GPIO line is missing");
    app.add_option("--weights", opt.cnn_weights, "CNN weight file (default: the installed one)");
    app.add_flag("--no-cnn", f.no_cnn, "classical estimator only");
    app.add_flag("-v,--verbose", f.verbose, "debug logging");
}

std::string trim(std::string s) {
    const auto a = s.find_first_not_of(" \t\r");
    const auto b = s.find_last_not_of(" \t\r");
    return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
}

// Reads key = value lines into argv words, checking each line on its own so
// that errors name file:line. Returns false (after printing) on any error.
bool read_config(const std::string& path, bool required, std::vector<std::string>& words) {
    std::ifstream in(path);
    if (!in) {
        if (!required) return true;
        std::fprintf(stderr, "gyrod: %s: cannot open config file\n", path.c_str());
        return false;
    }
    std::string line;
    for (int no = 1; std::getline(in, line); ++no) {
        line = trim(line.substr(0, line.find('#')));
        if (line.empty()) continue;
        const auto eq = line.find('=');
        if (eq == std::string::npos) {
            std::fprintf(stderr, "gyrod: %s:%d: expected key = value\n", path.c_str(), no);
            return false;
        }
        const std::string key = trim(line.substr(0, eq)), value = trim(line.substr(eq + 1));
        if (key == "config" || key == "print-config" || key == "help" || key == "version") {
            std::fprintf(stderr, "gyrod: %s:%d: '%s' cannot be set in a config file\n", path.c_str(), no, key.c_str());
            return false;
        }
        std::vector<std::string> one = {"--" + key};
        const bool is_flag = key == "no-cnn" || key == "verbose" || key == "gpio-required";
        if (is_flag) {
            if (value != "true" && value != "false") {
                std::fprintf(stderr, "gyrod: %s:%d: %s wants true or false\n", path.c_str(), no, key.c_str());
                return false;
            }
            if (value == "false") continue;
        } else {
            one.push_back(value);
        }
        // Check this line alone against a scratch copy of the options.
        gyrod::DaemonOptions scratch;
        Flags sf;
        CLI::App check;
        add_options(check, scratch, sf);
        std::vector<std::string> args(one.rbegin(), one.rend());
        try {
            check.parse(args);
        } catch (const CLI::ParseError& e) {
            std::fprintf(stderr, "gyrod: %s:%d: %s\n", path.c_str(), no, e.what());
            return false;
        }
        words.insert(words.end(), one.begin(), one.end());
    }
    return true;
}

// The effective configuration in the config file's own format, so the output
// can be saved as gyrod.conf and read back.
void print_config(const CLI::App& app, const std::vector<std::string>& sources) {
    std::printf("# gyrod %s effective configuration\n", gyrod::kRelease);
    for (const std::string& s : sources) std::printf("source = %s\n", s.c_str());
    for (const CLI::Option* o : app.get_options()) {
        if (o->get_lnames().empty()) continue;
        const std::string& name = o->get_lnames().front();
        if (name == "source" || name == "help" || name == "version" || name == "config" || name == "print-config")
            continue;
        if (o->get_expected_max() == 0) {
            std::printf("%s = %s\n", name.c_str(), o->count() > 0 ? "true" : "false");
            continue;
        }
        const std::string value = o->count() > 0 ? o->results().back() : o->get_default_str();
        if (value.empty())
            std::printf("# %s =   (unset)\n", name.c_str());
        else
            std::printf("%s = %s\n", name.c_str(), value.c_str());
    }
}

}  // namespace

int main(int argc, char** argv) {
    gyrod::DaemonOptions opt;
    Flags f;
    // First pass: only --config and --print-config, so the file can be read first.
    std::string config = "/etc/gyrod/gyrod.conf";
    bool config_given = false;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--config" && i + 1 < argc) { config = argv[++i]; config_given = true; }
        else if (a.rfind("--config=", 0) == 0) { config = a.substr(9); config_given = true; }
    }
    std::vector<std::string> words;
    if (!read_config(config, config_given, words)) return 1;
    // --source repeats, so it would add to the file's list; the command line replaces it instead.
    bool cli_sources = false;
    for (int i = 1; i < argc; ++i)
        if (std::string a = argv[i]; a == "--source" || a.rfind("--source=", 0) == 0) cli_sources = true;
    if (cli_sources) {
        for (size_t i = 0; i + 1 < words.size();) {
            if (words[i] == "--source")
                words.erase(words.begin() + long(i), words.begin() + long(i) + 2);
            else
                ++i;
        }
    }

    CLI::App app{"gyrod - IMU gyro bias calibration daemon"};
    app.set_version_flag("--version", std::string("gyrod ") + gyrod::kRelease);
    add_options(app, opt, f);
    app.add_option("--config", f.config, "config file of key = value lines (default /etc/gyrod/gyrod.conf)");
    app.add_flag("--print-config", f.print_config, "print the effective configuration and exit");
    // CLI11 wants the words reversed, program name excluded; command line after the file, so it wins.
    std::vector<std::string> all = words;
    for (int i = 1; i < argc; ++i) all.emplace_back(argv[i]);
    std::vector<std::string> rev(all.rbegin(), all.rend());
    try {
        app.parse(rev);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }
    if (!f.sources.empty()) opt.sources = f.sources;
    if (f.print_config) {
        print_config(app, opt.sources);
        return 0;
    }
    gyrod::set_log_verbose(f.verbose);
    opt.use_cnn = !f.no_cnn;
    gyrod::Daemon daemon(opt);
    if (auto st = daemon.setup(); !st.ok()) {
        GYROD_LOG_ERROR("startup failed: %s", st.error().message.c_str());
        return 1;
    }
    return daemon.run();
}
