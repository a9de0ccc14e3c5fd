// The man pages keep up with the programs: every option --help lists is on
// its page, every config key in gyrod.conf(5), every request in gyrod-protocol(7).
#include <catch2/catch.hpp>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>

#include "gyrod/version.h"
#include "support/test_support.h"

using namespace gyrod;

namespace {
std::string help_of(const std::vector<std::string>& argv) {
    test::TempDir dir;
    test::Process p(argv, dir / "help");
    // Generous: the machine is shared, and a loaded one must not fail this.
    for (int i = 0; i < 500 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const int status = p.stop();
    const std::string out = test::read_file(dir / "help");
    INFO(argv[0] << " printed: " << out);
    REQUIRE(status == 0);
    return out;
}

std::set<std::string> long_options(const std::string& help) {
    std::set<std::string> out;
    const std::regex opt("--([a-z][a-z0-9-]*)");
    for (auto it = std::sregex_iterator(help.begin(), help.end(), opt); it != std::sregex_iterator(); ++it)
        out.insert((*it)[1]);
    return out;
}

std::string page(const std::string& name) {
    const std::string text = test::read_file(std::string(GYROD_SOURCE_DIR) + "/docs/man/" + name + ".scd");
    REQUIRE(!text.empty());
    return text;
}
}  // namespace

TEST_CASE("man: every gyrod option is in gyrod(8), and every config key in gyrod.conf(5)", "[system][man]") {
    const std::set<std::string> opts = long_options(help_of({GYROD_BIN, "--help"}));
    REQUIRE(opts.size() > 20);
    const std::string man8 = page("gyrod.8"), man5 = page("gyrod.conf.5");
    for (const std::string& o : opts) {
        INFO("--" << o);
        CHECK(man8.find("*--" + o + "*") != std::string::npos);
        if (o == "help" || o == "version" || o == "config" || o == "print-config") continue;
        CHECK(man5.find("*" + o + "*") != std::string::npos);
    }
}

TEST_CASE("man: every gyroctl command and option is in gyroctl(1)", "[system][man]") {
    const std::string gyroctl = std::string(GYROD_TOOLS_DIR) + "/gyroctl";
    const std::string help = help_of({gyroctl, "--help"});
    const std::string man1 = page("gyroctl.1");
    std::set<std::string> commands;
    const std::regex cmd("\n  ([a-z]+) {2,}");
    const std::string subs = help.substr(help.find("Subcommands:"));
    for (auto it = std::sregex_iterator(subs.begin(), subs.end(), cmd); it != std::sregex_iterator(); ++it)
        commands.insert((*it)[1]);
    REQUIRE(commands.count("wait") == 1);
    for (const std::string& c : commands) {
        INFO(c);
        CHECK(man1.find("*" + c + "*") != std::string::npos);
        for (const std::string& o : long_options(help_of({gyroctl, c, "--help"}))) {
            INFO(c << " --" << o);
            CHECK(man1.find("*--" + o + "*") != std::string::npos);
        }
    }
    for (const std::string& o : long_options(help)) {
        INFO("--" << o);
        CHECK(man1.find("*--" + o + "*") != std::string::npos);
    }
}

TEST_CASE("man: every installed tool has its page, with every option --help lists", "[system][man]") {
    const std::string tools = GYROD_TOOLS_DIR;
    for (const char* name : {"gyro-sim", "gyro-allan", "gyro-eval", "gyro-train", "gyro-fake-iio", "gyro-phone-sim",
                             "gyro-bench", "gyro-iio-bench", "gyro-cnn-bench"}) {
        INFO(name);
        const std::string man1 = page(std::string(name) + ".1");
        CHECK(man1.rfind(std::string(name) + "(1)\n", 0) == 0);
        for (const std::string& o : long_options(help_of({tools + "/" + name, "--help"}))) {
            INFO(name << " --" << o);
            CHECK(man1.find("*--" + o + "*") != std::string::npos);
        }
    }
}

TEST_CASE("man: every request gyrod parses is in gyrod-protocol(7)", "[system][man]") {
    const std::string man7 = page("gyrod-protocol.7");
    // The ERROR for an unknown command lists them all.
    test::TempDir dir;
    test::Process p(
        {GYROD_BIN, "--config", "/dev/null", "--source", "sim:", "--socket", dir / "s", "--state-dir", dir / "state"},
        dir / "log");
    auto c = test::connect_when_up(dir / "s");
    REQUIRE(c.ok());
    REQUIRE(c->read_line(3000).ok());
    REQUIRE(c->send(R"({"cmd":"fly"})").ok());
    std::string error;
    for (int i = 0; i < 20 && error.empty(); ++i) {
        auto line = c->read_line(1000);
        REQUIRE(line.ok());
        if (*line && client::line_class(**line) == "ERROR") error = **line;
    }
    std::smatch m;
    REQUIRE(std::regex_search(error, m, std::regex("\\(([a-z, ]+)\\)")));
    std::string list = m[1];
    for (size_t pos = 0; pos < list.size();) {
        const size_t comma = list.find(',', pos);
        const std::string name = list.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
        INFO(name);
        CHECK(man7.find("{\"cmd\":\"" + name + "\"}") != std::string::npos);
        pos = comma == std::string::npos ? list.size() : comma + 2;
    }
}

TEST_CASE("every program answers --version with its name and the project's version", "[system][man]") {
    const std::string tools = GYROD_TOOLS_DIR;
    const std::vector<std::string> programs = {GYROD_BIN,
                                               tools + "/gyroctl",
                                               tools + "/gyro-sim",
                                               tools + "/gyro-phone-sim",
                                               tools + "/gyro-fake-iio",
                                               tools + "/gyro-train",
                                               tools + "/gyro-eval",
                                               tools + "/gyro-allan",
                                               tools + "/gyro-bench",
                                               tools + "/gyro-iio-bench",
                                               tools + "/gyro-cnn-bench"};
    for (const std::string& program : programs) {
        const std::string name = program.substr(program.rfind('/') + 1);
        INFO(name);
        const std::string out = help_of({program, "--version"});
        INFO("printed: " << out);
        CHECK(out.rfind(name + " " GYROD_VERSION, 0) == 0);
        CHECK(out.find('\n') == out.size() - 1);
    }
}

TEST_CASE("debian/changelog's version is the project's version", "[system][man]") {
    const std::string changelog = test::read_file(std::string(GYROD_SOURCE_DIR) + "/debian/changelog");
    const auto open = changelog.find('('), close = changelog.find(')');
    REQUIRE(open != std::string::npos);
    REQUIRE(close > open);
    CHECK(changelog.substr(0, open) == "gyrod ");
    // A Debian revision (-1) may follow; the upstream part is the project's.
    const std::string version = changelog.substr(open + 1, close - open - 1);
    CHECK(version.substr(0, version.find('-')) == GYROD_VERSION);
}

namespace {
// What the bash completion offers for `words` (the last is the one being completed).
std::string complete(const std::string& file, const std::string& command, const std::vector<std::string>& words) {
    test::TempDir dir;
    std::string script = "source '" + file + "'\nCOMP_WORDS=(" + command;
    for (const auto& w : words) script += " '" + w + "'";
    script +=
        ")\nCOMP_CWORD=" + std::to_string(words.size()) + "\n_" + command + "\nprintf '%s\\n' \"${COMPREPLY[@]}\"\n";
    std::ofstream(dir / "t.sh") << script;
    test::Process p({"/bin/bash", "--norc", dir / "t.sh"}, dir / "out");
    for (int i = 0; i < 250 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    CHECK(p.stop() == 0);
    return test::read_file(dir / "out");
}
}  // namespace

TEST_CASE("bash completion knows every gyrod option and every gyroctl command and option", "[system][man]") {
    const std::string dir = std::string(GYROD_SOURCE_DIR) + "/tools/completion/";
    const std::string gyrod = test::read_file(dir + "gyrod"), gyroctl_text = test::read_file(dir + "gyroctl");
    const std::string help = help_of({GYROD_BIN, "--help"});
    for (const std::string& o : long_options(help)) {
        INFO("gyrod --" << o);
        CHECK(std::regex_search(gyrod, std::regex("--" + o + "[\\s\"]")));
    }
    // The schemes --source offers are those gyrod registers.
    std::smatch m;
    REQUIRE(std::regex_search(help, m, std::regex("repeatable \\(([a-z:, -]+)")));
    std::string schemes = m[1];
    for (size_t p; (p = schemes.find(", ")) != std::string::npos;) schemes.replace(p, 2, " ");
    for (std::istringstream in(schemes); in >> schemes;) {
        INFO(schemes);
        CHECK(std::regex_search(gyrod, std::regex("[\\s\"]" + schemes + "[\\s\"]")));
    }
    const std::string gyroctl = std::string(GYROD_TOOLS_DIR) + "/gyroctl";
    for (const std::string& o : long_options(help_of({gyroctl, "--help"})))
        CHECK(gyroctl_text.find("--" + o) != std::string::npos);
    for (const char* c : {"watch", "record", "status", "devices", "recalibrate", "reload", "wait", "state"}) {
        INFO(c);
        CHECK(gyroctl_text.find(std::string(" ") + c) != std::string::npos);
        for (const std::string& o : long_options(help_of({gyroctl, c, "--help"}))) {
            INFO(c << " --" << o);
            CHECK(gyroctl_text.find("--" + o) != std::string::npos);
        }
    }
    // And it runs: what bash offers.
    CHECK(complete(dir + "gyroctl", "gyroctl", {"wa"}) == "watch\nwait\n");
    CHECK(complete(dir + "gyroctl", "gyroctl", {"wait", "--state", "cal"}) == "calibrated\ncalibrating\n");
    CHECK(complete(dir + "gyroctl", "gyroctl", {"state", "ex"}) == "export\n");
    CHECK(complete(dir + "gyrod", "gyrod", {"--debug", "i"}) == "iio\n");
    CHECK(complete(dir + "gyrod", "gyrod", {"--calib"}) == "--calib-window\n");
}
