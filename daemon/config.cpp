#include "daemon/config.h"

#include <dirent.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <map>
#include <sstream>
#include <type_traits>

#include "daemon/protocol.h"
#include "daemon/virtual_device.h"
#include "drivers/source.h"
#include "model/base/file.h"
#include "model/base/text.h"

namespace gyrod {
namespace {

// Flag targets that are not DaemonOptions members.
struct Flags {
    std::vector<std::string> sources;
    bool verbose = false, no_cnn = false, print_config = false;
    std::string config, debug;
};

// A number in [lo, hi], checked on the text before CLI11 converts it:
// CLI::Range tests `v < lo || v > hi`, which NaN passes. One rule for every
// numeric option: a finite number (parse_number's rules), within the range.
CLI::Validator finite_in(double lo, double hi, bool integer) {
    const std::string range = "[" + CLI::detail::to_string(lo) + " - " + CLI::detail::to_string(hi) + "]";
    return CLI::Validator(
        [lo, hi, integer, range](std::string& text) -> std::string {
            double v = 0;
            const std::string_view t = trim(text, " \t");
            if (parse_number(t, v) != NumberVerdict::Ok)
                return "Value " + text + " not in range " + range + ": not a finite number";
            if (integer && v != std::floor(v))
                return "Value " + text + " not in range " + range + ": not a whole number";
            if (!(v >= lo && v <= hi)) return "Value " + text + " not in range " + range;
            return std::string();
        },
        range);
}

// A member of DaemonOptions, reached by a path of pointers to members:
// field(&DaemonOptions::calibrator, &CalibratorOptions::calib_window_s).
template <class... Members>
auto field(Members... path) {
    return [=](auto& options) -> auto& { return (options.*....*path); };
}

using D = DaemonOptions;

// Declares the options, each with what a reload does with it, so that a new
// option cannot be left out of the reload: there is no other list.
class Declare {
public:
    Declare(CLI::App& app, DaemonOptions& opt, std::vector<OptionRule>* rules) : app_(app), opt_(opt), rules_(rules) {}

    template <class Field>
    CLI::Option* option(const char* flag, OnReload when, Field f, const std::string& what) {
        return note(app_.add_option(flag, f(opt_), what), when, copier(f));
    }
    // A number in [lo, hi], with its default shown in --help.
    template <class Field, class R>
    CLI::Option* ranged(const char* flag, OnReload when, Field f, const std::string& what, R lo, R hi) {
        using T = std::remove_reference_t<decltype(f(opt_))>;
        return option(flag, when, f, what)
            ->check(finite_in(double(lo), double(hi), std::is_integral_v<T>))
            ->capture_default_str();
    }
    template <class Field>
    CLI::Option* flag(const char* name, OnReload when, Field f, const std::string& what) {
        return note(app_.add_flag(name, f(opt_), what), when, copier(f));
    }
    // An option whose target is not a DaemonOptions member: a live one is
    // applied by the reload itself (sources, virtual devices, logging).
    CLI::Option* other(CLI::Option* o, OnReload when) { return note(o, when, nullptr); }
    CLI::App& app() { return app_; }

private:
    template <class Field>
    static OptionRule::Apply copier(Field f) {
        return [f](DaemonOptions& running, const DaemonOptions& fresh) { f(running) = f(fresh); };
    }
    CLI::Option* note(CLI::Option* o, OnReload when, OptionRule::Apply apply) {
        if (rules_)
            rules_->push_back({o->get_lnames().front(), when, when == OnReload::Live ? std::move(apply) : nullptr});
        return o;
    }
    CLI::App& app_;
    DaemonOptions& opt_;
    std::vector<OptionRule>* rules_;
};

// --debug's value: known categories, at least one.
std::string check_debug_categories(const std::string& v) {
    std::string valid, unknown;
    for (const char* c : kDebugCategories) valid += std::string(valid.empty() ? "" : ", ") + c;
    for (size_t pos = 0; pos <= v.size();) {
        size_t end = v.find_first_of(", ", pos);
        if (end == std::string::npos) end = v.size();
        const std::string name = v.substr(pos, end - pos);
        pos = end + 1;
        if (name.empty()) continue;
        bool known = false;
        for (const char* c : kDebugCategories) known = known || name == c;
        if (!known) unknown += (unknown.empty() ? "" : ", ") + name;
    }
    if (!unknown.empty()) return "unknown debug category " + unknown + " (the categories: " + valid + ")";
    if (trim(v, ", ").empty()) return "no debug category given (the categories: " + valid + ")";
    return std::string();
}

constexpr OnReload Live = OnReload::Live, Restart = OnReload::Restart;

// Sources, arrays, the socket and the clients' limits.
void add_device_and_server_options(Declare& d, Flags& f) {
    d.other(d.app()
                .add_option("--source", f.sources, "source URI, repeatable (" + source_scheme_list() + "; see docs/)")
                ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll),
            Live);
    d.option("--virtual", Live, field(&D::virtuals),
             "virtual device over member devices, repeatable: NAME=dev1,dev2,...[,weights=auto|equal] "
             "(docs/arrays.md)")
        ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll)
        ->check([](const std::string& v) {
            auto spec = parse_virtual_spec(v);
            return spec.ok() ? std::string() : spec.error().message;
        });
    d.ranged("--array-fault-sigmas", Live, field(&D::array, &ArrayOptions::fault_sigmas),
             "a virtual device's member is excluded beyond this many sigma from the others", 2.0, 100.0);
    const auto server = [](auto member) { return field(&D::server, member); };
    d.option("--socket", Restart, server(&ServerOptions::socket_path), "Unix socket path")->capture_default_str();
    d.option("--socket-group", Restart, server(&ServerOptions::socket_group), "group owning the socket");
    d.option("--state-dir", Restart, field(&D::state, &StateOptions::state_dir), "directory of per-device state files")
        ->capture_default_str();
    d.ranged("--calib-window", Live, field(&D::calibrator, &CalibratorOptions::calib_window_s),
             "still seconds for the first estimate", 0.1, 600.0);
    d.ranged("--max-clients", Restart, server(&ServerOptions::max_clients), "maximum clients", 1, 4096);
    d.ranged("--client-queue", Restart, server(&ServerOptions::client_queue_s), "per-client queue, seconds of data",
             0.05, 60.0);
    d.ranged("--client-stall-timeout", Restart, server(&ServerOptions::client_stall_timeout_s),
             "disconnect a client whose queue stays full this long, s", 0.1, 3600.0);
    d.ranged("--client-idle-drop", Restart, server(&ServerOptions::idle_drop_s),
             "with every place taken, a client that neither watched nor asked this long gives its place, s", 1.0,
             86400.0);
    d.ranged("--clock-step", Restart, server(&ServerOptions::clock_step_s),
             "a realtime or boottime offset moving this much sends watchers a CLOCK line, s", 1e-6, 3600.0);
}

// The noise model, the estimator and the state: live, for devices started from then on.
void add_model_options(Declare& d) {
    const auto cal = [](auto member) { return field(&D::calibrator, member); };
    d.ranged("--noise-density", Live, field(&D::gyro_noise_density_rad_s_sqrt_hz),
             "gyro white noise density N, rad/s/sqrt(Hz) (0: from source, history or learned)", 0.0, 1.0);
    d.ranged("--bias-instability", Live, cal(&CalibratorOptions::bias_instability_rad_s),
             "gyro bias instability B, rad/s", 0.0, 1.0);
    d.ranged("--rrw", Live, cal(&CalibratorOptions::rrw_rad_s_sqrt_s), "gyro rate random walk K, rad/s/sqrt(s)", 0.0,
             1.0);
    d.ranged("--max-bias", Live, cal(&CalibratorOptions::max_abs_bias_rad_s),
             "reject bias estimates beyond this, rad/s", 1e-4, 10.0);
    d.ranged("--target-sigma", Live, cal(&CalibratorOptions::target_sigma_rad_s),
             "refining stops below this sigma, rad/s", 1e-7, 1.0);
    d.ranged("--transient-sigmas", Live, cal(&CalibratorOptions::transient_sigmas),
             "power-on transient amplitude modelled, sigmas of a 1 s mean (0: not modelled)", 0.0, 100.0);
    d.ranged("--transient-tau", Live, cal(&CalibratorOptions::transient_tau_s),
             "power-on transient settling time constant, s", 0.01, 60.0);
    d.ranged("--transient-settle", Live, cal(&CalibratorOptions::transient_settle_s),
             "still data later than this after power-up are settled whatever the transient's shape, s", 0.1, 600.0);
    d.ranged("--early-offset-probability", Live, cal(&CalibratorOptions::early_offset_probability),
             "that a boot's early still data hold more than that transient, until a device's boots tell (0: off)", 0.0,
             0.99);
    d.ranged("--offset-in-progress-probability", Live, cal(&CalibratorOptions::offset_in_progress_probability),
             "that such an offset is still on before the settle point, until a device's boots tell (0: off)", 0.0,
             0.99);
    d.ranged("--settling-shape-sigmas", Live, cal(&CalibratorOptions::settling_shape_sigmas),
             "how far a device's boots' settling must stand beyond the exponential, a normal deviate, before the "
             "transient takes its shape (1000: never)",
             0.0, 1000.0);
    d.ranged("--settling-shape-possible-sigmas", Live, cal(&CalibratorOptions::settling_shape_possible_sigmas),
             "from this deviate up to --settling-shape-sigmas, the sigma takes that shape's offset in part, the bias "
             "served keeping the exponential (1000: never)",
             0.0, 1000.0);
    const auto state = [](auto member) { return field(&D::state, member); };
    d.ranged("--repeatability", Live, state(&StateOptions::default_repeatability_rad_s),
             "turn-on bias spread assumed at a device's second boot, then learned, rad/s", 1e-6, 1.0);
    d.flag("--spread-flat-below-noise", Live, state(&StateOptions::spread_flat_below_noise),
           "the learned spread's prior is flat below the boots' own noise: from six boots on the 3 sigma served "
           "holds, and the first second's sigma is a little wider");
    d.ranged("--state-write-interval", Live, state(&StateOptions::min_write_interval_s),
             "least time between steady-state writes of the state file, s", 0.0, 86400.0);
    d.ranged("--state-retry-interval", Restart, state(&StateOptions::write_retry_interval_s),
             "retry a failed state write this often, s", 0.1, 3600.0);
    d.ranged("--history-boots", Live, state(&StateOptions::history_boots), "boots remembered per device", 1, 1000);
    d.ranged("--no-data-timeout", Live, field(&D::no_data_timeout_s), "no samples this long is state no-data, s", 0.01,
             3600.0);
}

// Every option, with its range check and what a reload does with it; used
// for the config file too.
void add_options(CLI::App& app, DaemonOptions& opt, Flags& f, std::vector<OptionRule>* rules = nullptr) {
    app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
    Declare d(app, opt, rules);
    add_device_and_server_options(d, f);
    add_model_options(d);
    d.ranged("--rt-priority", Restart, field(&D::rt_priority), "SCHED_FIFO priority and mlockall (0: off)", 0, 99);
    const auto gpio = [](auto member) { return field(&D::gpio, member); };
    d.option("--gpio-led", Restart, gpio(&GpioOptions::led),
             "status LED line: CHIP:OFFSET or a line name, '!' for active-low");
    d.option("--gpio-button", Restart, gpio(&GpioOptions::button), "recalibrate button line");
    d.option("--gpio-stationary", Restart, gpio(&GpioOptions::stationary), "'platform is stationary' input line");
    d.ranged("--gpio-debounce", Restart, gpio(&GpioOptions::debounce_s), "button debounce, s", 0.0, 2.0);
    d.flag("--gpio-required", Restart, gpio(&GpioOptions::required),
           "fail at startup when a configured GPIO line is missing");
    d.option("--weights", Restart, field(&D::cnn_weights), "CNN weight file (default: the installed one)");
    d.other(app.add_flag("--no-cnn", f.no_cnn, "classical estimator only"), Restart);
    d.other(app.add_flag("-v,--verbose", f.verbose, "debug logging"), Live);
    d.other(app.add_option("--debug", f.debug,
                           "debug logging for these categories only: daemon, server, state, gpio, iio, phone, file "
                           "or all")
                ->check(check_debug_categories),
            Live);
}

}  // namespace

const std::vector<OptionRule>& option_rules() {
    static const std::vector<OptionRule> rules = [] {
        std::vector<OptionRule> out;
        CLI::App app;
        DaemonOptions scratch;
        Flags flags;
        add_options(app, scratch, flags, &out);
        return out;
    }();
    return rules;
}

bool is_startup_only(std::string_view key) {
    return key == "config" || key == "print-config" || key == "help" || key == "version";
}

namespace {

// The effective configuration in the config file's own format, so the output
// can be saved as gyrod.conf and read back.
// Each value is followed by where it came from ("# file:line", "# command
// line", "# default").
struct Origins {
    std::map<std::string, std::string> of_key;         // key -> the origin of its last value
    std::map<std::string, std::string> of_list_value;  // "source=URI" -> its origin
};

Origins origins_of(const std::vector<std::string>& file_words, const std::vector<std::string>& word_origins,
                   const std::vector<std::string>& cli_args) {
    Origins o;
    auto note = [&o](const std::string& word, const std::string& origin) {
        if (word.rfind("--", 0) != 0) return;
        const size_t eq = word.find('=');
        const std::string key = word.substr(2, eq == std::string::npos ? std::string::npos : eq - 2);
        o.of_key[key] = origin;
        if (eq != std::string::npos) o.of_list_value[key + "=" + word.substr(eq + 1)] = origin;
    };
    for (size_t i = 0; i < file_words.size(); ++i)
        note(file_words[i], i < word_origins.size() ? word_origins[i] : std::string("config file"));
    for (size_t i = 0; i < cli_args.size(); ++i) {
        std::string w = cli_args[i];
        // "--key value": the value is the next word.
        if (w.rfind("--", 0) == 0 && w.find('=') == std::string::npos && i + 1 < cli_args.size() &&
            cli_args[i + 1].rfind("-", 0) != 0)
            w += "=" + cli_args[i + 1];
        note(w, "command line");
    }
    return o;
}

std::string format_config(const CLI::App& app, const std::vector<std::string>& sources, const Origins& origins) {
    std::string out = std::string("# gyrod ") + kRelease + " effective configuration\n";
    auto line = [&out](const std::string& key, const std::string& value, const std::string& origin) {
        // '#' would start a comment, and a line cannot hold a newline.
        if (value.find_first_of("#\n\r") != std::string::npos)
            out += "# " + key + ": the value cannot be written in a config file\n";
        else
            out += key + " = " + value + "  # " + origin + "\n";
    };
    auto list_origin = [&origins](const std::string& key, const std::string& value) {
        const auto it = origins.of_list_value.find(key + "=" + value);
        return it == origins.of_list_value.end() ? std::string("command line") : it->second;
    };
    if (sources.empty()) out += "# source =   (none: gyrod will not start)\n";
    for (const std::string& s : sources) line("source", s, list_origin("source", s));
    if (const CLI::Option* v = app.get_option_no_throw("--virtual"))
        for (const std::string& s : v->results()) line("virtual", s, list_origin("virtual", s));
    for (const CLI::Option* o : app.get_options()) {
        if (o->get_lnames().empty()) continue;
        const std::string& name = o->get_lnames().front();
        if (name == "source" || name == "virtual" || is_startup_only(name)) continue;
        const auto found = origins.of_key.find(name);
        const std::string origin = o->count() == 0                 ? "default"
                                   : found == origins.of_key.end() ? "command line"
                                                                   : found->second;
        if (o->get_expected_max() == 0) {
            out += name + " = " + (o->count() > 0 ? "true" : "false") + "  # " + origin + "\n";
            continue;
        }
        const std::string value = o->count() > 0 ? o->results().back() : o->get_default_str();
        if (value.empty())
            out += "# " + name + " =   (unset)\n";
        else
            line(name, value, origin);
    }
    return out;
}

// What each option was given as, for telling what a reload changes.
std::map<std::string, std::string> settings_of(const CLI::App& app) {
    std::map<std::string, std::string> out;
    for (const CLI::Option* o : app.get_options()) {
        if (o->get_lnames().empty()) continue;
        const std::string& name = o->get_lnames().front();
        if (name == "source" || is_startup_only(name) || o->count() == 0) continue;
        std::string value;
        for (const std::string& r : o->results()) value += (value.empty() ? "" : " ") + r;
        out[name] = o->get_expected_max() == 0 ? "true" : value;
    }
    return out;
}

Startup fail(std::string message) {
    Startup s;
    s.exit_code = 1;
    s.error = "gyrod: " + std::move(message) + "\n";
    return s;
}

}  // namespace

Status parse_config_text(std::string_view text, const std::string& origin, std::vector<std::string>& words,
                         std::vector<std::string>* origins) {
    std::vector<std::string> out, out_origins;
    // One scratch parser checks each line alone (CLI11 clears it per parse).
    DaemonOptions scratch;
    Flags scratch_flags;
    CLI::App check;
    add_options(check, scratch, scratch_flags);
    int no = 0;
    std::map<std::string, int> first_line;  // key -> the line it was first given on
    for (size_t pos = 0; pos < text.size();) {
        ++no;
        size_t nl = text.find('\n', pos);
        if (nl == std::string_view::npos) nl = text.size();
        std::string_view raw = text.substr(pos, nl - pos);
        pos = nl + 1;
        if (!raw.empty() && raw.back() == '\r') raw.remove_suffix(1);  // CRLF line ends
        const auto where = [&](const std::string& what) {
            return make_error(EINVAL, origin + ":" + std::to_string(no) + ": " + what);
        };
        if (has_control_characters(raw)) return where("control character in line");
        std::string_view line = trim(raw.substr(0, raw.find('#')), " \t\r");
        if (line.empty()) continue;
        const auto eq = line.find('=');
        if (eq == std::string_view::npos) return where("expected key = value");
        const std::string key(trim(line.substr(0, eq), " \t\r"));
        const std::string value(trim(line.substr(eq + 1), " \t\r"));
        if (is_startup_only(key)) return where("'" + key + "' cannot be set in a config file");
        if (key.empty() || key.find_first_not_of("abcdefghijklmnopqrstuvwxyz0123456789-") != std::string::npos ||
            key.front() == '-')
            return where("'" + key + "' is not a key (keys are the long options, e.g. calib-window)");

        const CLI::Option* option = check.get_option_no_throw("--" + key);
        if (option == nullptr) return where("unknown key '" + key + "'");
        // Only list keys (source, virtual) repeat; a second value of any other would
        // silently win over the first.
        if (const auto [it, fresh] = first_line.emplace(key, no); !fresh && option->get_expected_max() <= 1)
            return where("'" + key + "' is given twice (first on line " + std::to_string(it->second) + ")");
        std::string word = "--" + key;
        if (option->get_expected_max() == 0) {
            if (value != "true" && value != "false") return where(key + " wants true or false");
            if (value == "false") continue;
        } else {
            if (value.empty()) return where(key + " needs a value (leave the line out for the default)");
            // --key=value, so a value that starts with '-' stays a value.
            word += "=" + value;
        }
        try {
            std::vector<std::string> args = {word};
            check.parse(args);
        } catch (const CLI::Error& e) { return where(e.what()); }
        out.push_back(std::move(word));
        out_origins.push_back(origin + ":" + std::to_string(no));
    }
    words.insert(words.end(), out.begin(), out.end());
    if (origins) origins->insert(origins->end(), out_origins.begin(), out_origins.end());
    return Ok{};
}

namespace {
Status read_one_config_file(const std::string& path, bool required, std::vector<std::string>& words,
                            std::vector<std::string>* origins) {
    auto text = read_file(path, kMaxConfigFileBytes, "config file");
    if (!text.ok()) {
        const int code = text.error().code;
        if (!required && code == ENOENT) return Ok{};
        // Not a regular file, or too large: read_file() says which.
        if (code == EINVAL || code == EFBIG) return text.error();
        return make_error(code, path + ": cannot open config file");
    }
    return parse_config_text(*text, path, words, origins);
}

// The *.conf names in dir, sorted; none when dir is missing.
Result<std::vector<std::string>> drop_in_names(const std::string& dir) {
    std::vector<std::string> names;
    DIR* d = ::opendir(dir.c_str());
    if (!d) {
        if (errno == ENOENT || errno == ENOTDIR) return names;
        return make_error(errno, dir + ": cannot read the drop-in directory: " + std::strerror(errno));
    }
    while (const dirent* e = ::readdir(d)) {
        const std::string_view name = e->d_name;
        if (name.size() > 5 && name.substr(name.size() - 5) == ".conf" && name.front() != '.') names.emplace_back(name);
    }
    ::closedir(d);
    std::sort(names.begin(), names.end());
    return names;
}
}  // namespace

Status read_config_file(const std::string& path, bool required, std::vector<std::string>& words,
                        std::vector<std::string>* origins) {
    if (path == "/dev/null") return Ok{};       // the usual way to say "no config file"
    std::vector<std::string> all, all_origins;  // nothing is appended unless every file parses
    if (auto st = read_one_config_file(path, required, all, &all_origins); !st.ok()) return st;
    const std::string dir = path + ".d";
    auto names = drop_in_names(dir);
    if (!names.ok()) return names.error();
    for (const std::string& name : *names)
        if (auto st = read_one_config_file(dir + "/" + name, true, all, &all_origins); !st.ok()) return st;
    words.insert(words.end(), all.begin(), all.end());
    if (origins) origins->insert(origins->end(), all_origins.begin(), all_origins.end());
    return Ok{};
}

Startup parse_options(const std::vector<std::string>& file_words, const std::vector<std::string>& cli_args,
                      DaemonOptions& options, StartupFlags& flags, const std::vector<std::string>& word_origins) {
    Flags f;
    CLI::App app{"gyrod - IMU gyro bias calibration daemon", "gyrod"};
    app.set_version_flag("--version", std::string("gyrod ") + kRelease);
    add_options(app, options, f);
    app.add_option("--config", f.config,
                   std::string("config file of key = value lines (default ") + kDefaultConfigPath + ")");
    app.add_flag("--print-config", f.print_config, "print the effective configuration and exit");

    // --source repeats, so it would add to the file's list; the command line replaces it instead.
    bool cli_sources = false;
    for (const std::string& a : cli_args)
        if (a == "--source" || a.rfind("--source=", 0) == 0) cli_sources = true;
    std::vector<std::string> all;
    for (const std::string& w : file_words)
        if (!(cli_sources && w.rfind("--source=", 0) == 0)) all.push_back(w);
    // The command line after the file, so it wins. CLI11 wants the words reversed.
    all.insert(all.end(), cli_args.begin(), cli_args.end());
    std::vector<std::string> reversed(all.rbegin(), all.rend());
    Startup s;
    try {
        app.parse(reversed);
    } catch (const CLI::ParseError& e) {
        std::ostringstream out, err;
        s.exit_code = app.exit(e, out, err);
        s.output = out.str();
        s.error = err.str();
        return s;
    }
    if (!f.sources.empty()) options.sources = f.sources;
    options.use_cnn = !f.no_cnn;
    s.settings = settings_of(app);
    flags.verbose = f.verbose;
    flags.debug_categories = f.debug;
    flags.print_config = f.print_config;
    if (f.print_config) {
        s.output = format_config(app, options.sources, origins_of(file_words, word_origins, cli_args));
        return s;
    }
    s.run = true;
    return s;
}

ConfigSource config_source(int argc, const char* const* argv) {
    ConfigSource c;
    for (int i = 1; i < argc; ++i) c.cli_args.emplace_back(argv[i]);
    // The file is read before the full parse, so find --config first.
    for (size_t i = 0; i < c.cli_args.size(); ++i) {
        const std::string& a = c.cli_args[i];
        if (a == "--config" && i + 1 < c.cli_args.size()) {
            c.path = c.cli_args[++i];
            c.required = true;
        } else if (a.rfind("--config=", 0) == 0) {
            c.path = a.substr(9);
            c.required = true;
        }
    }
    return c;
}

Startup load_options(const ConfigSource& source, DaemonOptions& options, StartupFlags& flags) {
    std::vector<std::string> words, origins;
    if (auto st = read_config_file(source.path, source.required, words, &origins); !st.ok())
        return fail(st.error().message);
    Startup s = parse_options(words, source.cli_args, options, flags, origins);
    if (s.run && options.sources.empty())
        return fail("no source configured: " +
                    (source.path == "/dev/null"
                         ? std::string("no config file was read")
                         : source.path + " (and " + source.path + ".d/*.conf) has no source line") +
                    " and no --source was given. gyrod never serves simulated data unasked: name the device "
                    "(source = iio:, source = serial:/dev/ttyACM0,format=auto, ...) or ask for source = sim:");
    return s;
}

Startup parse_command_line(int argc, const char* const* argv, DaemonOptions& options, StartupFlags& flags) {
    return load_options(config_source(argc, argv), options, flags);
}

}  // namespace gyrod
