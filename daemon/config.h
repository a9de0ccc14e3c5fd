// gyrod's configuration: an optional file of `key = value` lines (keys are the
// long flags, '#' starts a comment) and the command line, which wins. The file
// is read line by line so that every error names file:line; the values are then
// parsed and range-checked with the same rules as the flags.
#pragma once
#include <functional>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "daemon/options.h"
#include "model/base/result.h"

namespace gyrod {

inline constexpr const char* kDefaultConfigPath = "/etc/gyrod/gyrod.conf";
// A config file is a few kB; anything near this is not one.
constexpr size_t kMaxConfigFileBytes = size_t(1) << 20;

// Settings that steer startup, not the daemon.
struct StartupFlags {
    bool verbose = false;          // debug logging
    std::string debug_categories;  // debug logging for these categories ("iio,server")
    bool print_config = false;     // print the effective configuration and exit
};

// Config text to `--key=value` words. origin names the text in errors
// ("/etc/gyrod/gyrod.conf:12: ..."). Nothing is appended on error. With
// `origins`, each word's "file:line" is appended there too.
Status parse_config_text(std::string_view text, const std::string& origin, std::vector<std::string>& words,
                         std::vector<std::string>* origins = nullptr);

// The file at path, then its drop-ins: path + ".d/*.conf" in name order
// (as systemd and chrony's sourcedir), each a config file of its own whose
// values come after the main file's, so a later one wins. A missing file is
// not an error unless required; a missing drop-in directory never is.
Status read_config_file(const std::string& path, bool required, std::vector<std::string>& words,
                        std::vector<std::string>* origins = nullptr);

// The --debug categories: every module that logs, and "all".
inline constexpr const char* kDebugCategories[] = {"daemon", "server", "state", "gpio", "iio", "phone", "file", "all"};

// What a reload does with an option, said where the option is declared
// (config.cpp), so that no option is missed by a reload.
enum class OnReload : uint8_t {
    Live,     // applied by a reload: at once, or to the devices started from then on
    Restart,  // kept until gyrod starts again; a reload that changes it says so (needs_restart)
};
struct OptionRule {
    using Apply = std::function<void(DaemonOptions& running, const DaemonOptions& fresh)>;
    std::string key;  // the long name, as a config file writes it
    OnReload on_reload = OnReload::Restart;
    // A live option's value copied into the running options; null for the
    // live ones the reload applies itself: source, verbose and debug.
    Apply apply;
};
// Every option gyrod and its config file take, in --help's order.
const std::vector<OptionRule>& option_rules();
// The command line's own (config, print-config, help, version): they say
// what to read or print, and a config file cannot set them.
bool is_startup_only(std::string_view key);

// What main does next.
struct Startup {
    bool run = false;  // false: exit with exit_code (help, version, --print-config or an error)
    int exit_code = 0;
    std::string output;                           // for stdout: help, version or the effective configuration
    std::string error;                            // for stderr
    std::map<std::string, std::string> settings;  // every option given (file or command line), but sources
};

// Where the configuration comes from: kept, so that a reload reads it the same way.
struct ConfigSource {
    std::string path = kDefaultConfigPath;
    bool required = false;  // --config given: the file must exist
    std::vector<std::string> cli_args;
};
ConfigSource config_source(int argc, const char* const* argv);
// Reads the file and its drop-ins (again) and parses them with the command
// line. No source at all is an error that names the file: gyrod never falls
// back to simulated data.
Startup load_options(const ConfigSource& source, DaemonOptions& options, StartupFlags& flags);

// file_words (from the config file) then cli_args (argv without the program
// name). --source on the command line replaces the file's sources.
// word_origins, when given, is parallel to file_words: --print-config then
// shows where each value came from.
Startup parse_options(const std::vector<std::string>& file_words, const std::vector<std::string>& cli_args,
                      DaemonOptions& options, StartupFlags& flags, const std::vector<std::string>& word_origins = {});

// The whole startup: finds --config in argv, reads that file (or the default
// one when present), then parses both.
Startup parse_command_line(int argc, const char* const* argv, DaemonOptions& options, StartupFlags& flags);

}  // namespace gyrod
