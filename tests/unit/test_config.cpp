// The config file parser and the option layering (file, then command line).
#include <catch2/catch.hpp>
#include <set>
#include <sstream>

#include "daemon/config.h"

using namespace gyrod;

namespace {
std::string config_error(const std::string& text) {
    std::vector<std::string> words;
    auto st = parse_config_text(text, "t.conf", words);
    REQUIRE_FALSE(st.ok());
    CHECK(words.empty());
    return st.error().message;
}
}  // namespace

TEST_CASE("config lines become --key=value words, comments and blanks are skipped", "[unit][config]") {
    std::vector<std::string> words;
    auto st = parse_config_text(
        "# c\n\n  calib-window = 2.5  # trailing\nsource = sim:seed=3,rate=100\n"
        "no-cnn = true\nverbose = false\r\n",
        "t.conf", words);
    INFO((st.ok() ? std::string() : st.error().message));
    REQUIRE(st.ok());
    CHECK(words == std::vector<std::string>{"--calib-window=2.5", "--source=sim:seed=3,rate=100", "--no-cnn"});
}

TEST_CASE("config errors name file:line and say what is wrong", "[unit][config]") {
    CHECK(config_error("calib-window = 9000\n").rfind("t.conf:1: --calib-window: Value 9000 not in range", 0) == 0);
    CHECK(config_error("# ok\n\ncolour = red\n") == "t.conf:3: unknown key 'colour'");
    CHECK(config_error("just words\n") == "t.conf:1: expected key = value");
    CHECK(config_error("no-cnn = maybe\n") == "t.conf:1: no-cnn wants true or false");
    CHECK(config_error("config = /etc/x\n") == "t.conf:1: 'config' cannot be set in a config file");
    CHECK(config_error("max-clients = many\n").rfind("t.conf:1:", 0) == 0);
    CHECK(config_error("max-clients = 10\n--verbose = true\n").rfind("t.conf:2: '--verbose' is not a key", 0) == 0);
    CHECK(config_error("socket = /tmp/a\x01 b\n") == "t.conf:1: control character in line");
    CHECK(config_error("source = sim:\r\rseed=1\r\n") == "t.conf:1: control character in line");
    CHECK(config_error(std::string("socket = a\0b\n", 13)) == "t.conf:1: control character in line");
    CHECK(config_error("rt-priority = -1\n").rfind("t.conf:1: --rt-priority:", 0) == 0);
    CHECK(config_error("socket-group =\n") ==
          "t.conf:1: socket-group needs a value (leave the line out for the default)");
    CHECK(config_error("= 3\n").rfind("t.conf:1: '' is not a key", 0) == 0);
}

TEST_CASE("a value that starts with '-' stays a value", "[unit][config]") {
    std::vector<std::string> words;
    REQUIRE(parse_config_text("source = --verbose\n", "t.conf", words).ok());
    DaemonOptions options;
    StartupFlags flags;
    const Startup s = parse_options(words, {}, options, flags);
    REQUIRE(s.run);
    CHECK(options.sources == std::vector<std::string>{"--verbose"});
    CHECK_FALSE(flags.verbose);
}

TEST_CASE("the command line wins over the file, and its --source replaces the file's", "[unit][config]") {
    std::vector<std::string> words;
    REQUIRE(
        parse_config_text("calib-window = 2\nsource = sim:seed=1\nsource = sim:seed=2\nmax-clients = 9\n", "t", words)
            .ok());
    {
        DaemonOptions options;
        StartupFlags flags;
        REQUIRE(parse_options(words, {"--calib-window", "3", "-v"}, options, flags).run);
        CHECK(options.calibrator.calib_window_s == 3.0);
        CHECK(options.server.max_clients == 9);
        CHECK(options.sources == std::vector<std::string>{"sim:seed=1", "sim:seed=2"});
        CHECK(flags.verbose);
        CHECK(options.use_cnn);
    }
    {
        DaemonOptions options;
        StartupFlags flags;
        REQUIRE(parse_options(words, {"--source=iio:bmi160", "--no-cnn"}, options, flags).run);
        CHECK(options.sources == std::vector<std::string>{"iio:bmi160"});
        CHECK_FALSE(options.use_cnn);
    }
    {
        DaemonOptions options;
        StartupFlags flags;
        const Startup s = parse_options(words, {"--max-clients", "0"}, options, flags);
        CHECK_FALSE(s.run);
        CHECK(s.exit_code != 0);
        CHECK(s.error.find("max-clients") != std::string::npos);
    }
}

TEST_CASE("gyrod --print-config prints a config file that reads back to the same options", "[unit][config]") {
    std::vector<std::string> words;
    REQUIRE(parse_config_text("calib-window = 2.5\nsource = sim:seed=3\ngpio-led = !gpiochip0:4\nno-cnn = true\n", "t",
                              words)
                .ok());
    DaemonOptions options;
    StartupFlags flags;
    const Startup first = parse_options(words, {"--print-config", "--socket", "/tmp/x#y"}, options, flags);
    REQUIRE_FALSE(first.run);
    CHECK(first.exit_code == 0);
    CHECK(first.output.find("\ncalib-window = 2.5  # config file\n") != std::string::npos);
    CHECK(first.output.find("\ngpio-led = !gpiochip0:4  # config file\n") != std::string::npos);
    CHECK(first.output.find("\nno-cnn = true  # config file\n") != std::string::npos);
    CHECK(first.output.find("\nmax-clients = 64  # default\n") != std::string::npos);
    // '#' would start a comment: such a value is named, not mangled.
    CHECK(first.output.find("\n# socket: the value cannot be written in a config file\n") != std::string::npos);

    std::vector<std::string> again;
    REQUIRE(parse_config_text(first.output, "printed", again).ok());
    DaemonOptions options2;
    StartupFlags flags2;
    const Startup second = parse_options(again, {"--print-config", "--socket", "/tmp/x#y"}, options2, flags2);
    // The same values; only the origins differ (the file, not the command line).
    const auto values = [](std::string text) {
        for (size_t p; (p = text.find("  # ")) != std::string::npos;) text.erase(p, text.find('\n', p) - p);
        return text;
    };
    CHECK(values(second.output) == values(first.output));
}

TEST_CASE("gyrod --help and --version exit 0 with their text", "[unit][config]") {
    DaemonOptions options;
    StartupFlags flags;
    const Startup help = parse_options({}, {"--help"}, options, flags);
    CHECK_FALSE(help.run);
    CHECK(help.exit_code == 0);
    CHECK(help.output.find("--calib-window") != std::string::npos);
    const Startup version = parse_options({}, {"--version"}, options, flags);
    CHECK_FALSE(version.run);
    CHECK(version.output.find("gyrod ") == 0);
}

TEST_CASE("a missing config file is an error only when it was asked for", "[unit][config]") {
    std::vector<std::string> words;
    CHECK(read_config_file("/nonexistent/gyrod.conf", false, words).ok());
    auto st = read_config_file("/nonexistent/gyrod.conf", true, words);
    REQUIRE_FALSE(st.ok());
    CHECK(st.error().message == "/nonexistent/gyrod.conf: cannot open config file");
}

TEST_CASE("a config key given twice is an error naming both lines, and source repeats", "[unit][config]") {
    CHECK(config_error("calib-window = 2\n# x\ncalib-window = 3\n") ==
          "t.conf:3: 'calib-window' is given twice (first on line 1)");
    CHECK(config_error("no-cnn = true\nno-cnn = false\n") == "t.conf:2: 'no-cnn' is given twice (first on line 1)");
    std::vector<std::string> words;
    REQUIRE(parse_config_text("source = sim:seed=1\nsource = sim:seed=2\n", "t", words).ok());
    CHECK(words.size() == 2);
}

TEST_CASE("every numeric option refuses NaN and infinity, which CLI11's Range lets through", "[unit][config]") {
    // Every option whose --help shows a range.
    DaemonOptions options;
    StartupFlags flags;
    const Startup help = parse_options({}, {"--help"}, options, flags);
    std::vector<std::string> ranged;
    for (size_t p = 0; (p = help.output.find("\n  --", p)) != std::string::npos; ++p) {
        const size_t end = help.output.find('\n', p + 1);
        const std::string line = help.output.substr(p + 3, end - p - 3);
        if (line.find(" - ") != std::string::npos && line.find('[') != std::string::npos)
            ranged.push_back(line.substr(0, line.find_first_of(" =")));
    }
    CHECK(ranged.size() >= 20);
    for (const std::string& flag : ranged)
        for (const char* value : {"nan", "NaN", "-nan", "inf", "-infinity", "1e999"}) {
            std::vector<std::string> words;
            const std::string key = flag.substr(2);
            const auto st = parse_config_text(key + " = " + value + "\n", "t.conf", words);
            INFO(flag << " = " << value);
            REQUIRE_FALSE(st.ok());
            CHECK(st.error().message.find("not a finite number") != std::string::npos);
            DaemonOptions o;
            CHECK_FALSE(parse_options({}, {flag + "=" + value}, o, flags).run);
        }
}

TEST_CASE("every option says what a reload does with it, in the one place it is declared", "[unit][config][reload]") {
    std::set<std::string> keys, applied_by_reload;
    for (const OptionRule& r : option_rules()) {
        CHECK(keys.insert(r.key).second);
        if (r.on_reload == OnReload::Live && !r.apply) applied_by_reload.insert(r.key);
        if (r.on_reload == OnReload::Restart) CHECK_FALSE(r.apply);
    }
    // The ones the reload applies itself, by name.
    CHECK(applied_by_reload == std::set<std::string>{"source", "verbose", "debug"});
    // Every key of the effective configuration has its rule, and every rule its key.
    DaemonOptions o;
    StartupFlags f;
    const std::string conf = parse_options({}, {"--source=sim:", "--virtual=v=a,b", "--print-config"}, o, f).output;
    std::set<std::string> printed;
    std::istringstream lines(conf);
    for (std::string line; std::getline(lines, line);) {
        if (line.rfind("# gyrod", 0) == 0) continue;
        const std::string body = line.rfind("# ", 0) == 0 ? line.substr(2) : line;
        const size_t end = body.find_first_of(" :");
        if (end != std::string::npos) printed.insert(body.substr(0, end));
    }
    CHECK(printed == keys);

    // A live rule copies its value into the running options; a restart one is left.
    DaemonOptions running, fresh;
    REQUIRE(parse_options({},
                          {"--source=sim:", "--calib-window=7", "--array-fault-sigmas=9", "--history-boots=5",
                           "--virtual=v=a,b", "--max-clients=3"},
                          fresh, f)
                .run);
    for (const OptionRule& r : option_rules())
        if (r.apply) r.apply(running, fresh);
    CHECK(running.calibrator.calib_window_s == 7);
    CHECK(running.array.fault_sigmas == 9);
    CHECK(running.state.history_boots == 5);
    CHECK(running.virtuals == std::vector<std::string>{"v=a,b"});
    CHECK(running.server.max_clients == DaemonOptions().server.max_clients);
    CHECK(running.sources.empty());  // the reload applies sources itself, device by device
}
