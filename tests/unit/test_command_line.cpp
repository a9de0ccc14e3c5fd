// The tools' command lines (tools/command_line.h): CLI11 behind one unit,
// with CLI11's behaviour: values of each type, the checks, subcommands,
// and what parse() tells a main to do.
#include <catch2/catch.hpp>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "tools/command_line.h"

using gyrod::cli::App;
using gyrod::cli::Parsed;

namespace {
Parsed parse(App& app, std::vector<std::string> words) {
    words.insert(words.begin(), "tool");
    std::vector<char*> argv;
    for (std::string& w : words) argv.push_back(w.data());
    return app.parse(int(argv.size()), argv.data());
}
}  // namespace

TEST_CASE("command line: each kind of value lands in its variable", "[unit][command-line]") {
    App app{"tool - a test"};
    double seconds = 1;
    int count = 0;
    uint64_t seed = 0;
    long long boot = 0;
    unsigned rounds = 0;
    std::string name;
    std::vector<double> windows;
    std::vector<std::string> files;
    bool json = false;
    app.add_option("--seconds", seconds, "s");
    app.add_option("--count", count, "n");
    app.add_option("--seed", seed, "seed");
    app.add_option("--boot", boot, "boot");
    app.add_option("--rounds", rounds, "rounds");
    app.add_option("-n,--name", name, "name");
    app.add_option("--windows", windows, "windows")->delimiter(',');
    app.add_option("files", files, "files");
    app.add_flag("--json", json, "json");
    const Parsed p = parse(app, {"--seconds", "2.5", "--count=7", "--seed", "18446744073709551615", "--boot", "-3",
                                 "--rounds", "4", "-n", "x", "--windows", "1,3,10", "--json", "a.csv", "b.csv"});
    CHECK_FALSE(p.stop);
    CHECK(seconds == 2.5);
    CHECK(count == 7);
    CHECK(seed == UINT64_MAX);
    CHECK(boot == -3);
    CHECK(rounds == 4);
    CHECK(name == "x");
    CHECK(windows == std::vector<double>{1, 3, 10});
    CHECK(files == std::vector<std::string>{"a.csv", "b.csv"});
    CHECK(json);
}

TEST_CASE("command line: a bad value or a missing option is a usage error, --help and --version are not",
          "[unit][command-line]") {
    auto make = [](App& app, int& rounds, std::string& out) {
        app.set_version_flag("--version", "tool 1.0");
        app.add_option("--rounds", rounds, "rounds")->check(gyrod::cli::range(1, 100))->capture_default_str();
        app.add_option("--out", out, "out")->required();
    };
    for (const std::vector<std::string>& words :
         std::vector<std::vector<std::string>>{{"--out", "x", "--rounds", "0"},
                                               {"--out", "x", "--rounds", "many"},
                                               {"--rounds", "5"},
                                               {"--out", "x", "--bogus"}}) {
        App app{"tool"};
        int rounds = 10;
        std::string out;
        make(app, rounds, out);
        INFO(words.front() << " ...");
        const Parsed p = parse(app, words);
        CHECK(p.stop);
        CHECK(p.usage_error);
        CHECK(p.exit_code != 0);
    }
    for (const char* word : {"--help", "--version"}) {
        App app{"tool"};
        int rounds = 10;
        std::string out;
        make(app, rounds, out);
        const Parsed p = parse(app, {word});
        CHECK(p.stop);
        CHECK_FALSE(p.usage_error);
        CHECK(p.exit_code == 0);
    }
}

TEST_CASE("command line: validators of our own, members, and subcommands", "[unit][command-line]") {
    // One App per case: each holds only what its parse needs.
    App app{"tool"};
    app.require_subcommand(1);
    double rate = 0;
    std::string state = "calibrated";
    int count = 0;
    const gyrod::cli::Validator above_zero(
        [](std::string& text) { return std::strtod(text.c_str(), nullptr) > 0 ? std::string() : "not > 0"; },
        "NUMBER > 0");
    App* watch = app.add_subcommand("watch", "stream");
    watch->add_option("--rate", rate, "rate")->check(above_zero);
    watch->add_option("--count", count, "count")->check(gyrod::cli::positive_number());

    Parsed p = parse(app, {"watch", "--rate", "5", "--count", "3"});
    CHECK_FALSE(p.stop);
    CHECK(app.chosen_subcommand() == "watch");
    CHECK(rate == 5);
    CHECK(count == 3);

    App again{"tool"};
    App* w2 = again.add_subcommand("watch", "stream");
    w2->add_option("--rate", rate, "rate")->check(above_zero);
    p = parse(again, {"watch", "--rate", "-1"});
    CHECK(p.usage_error);

    App members{"tool"};
    App* w3 = members.add_subcommand("wait", "wait");
    w3->add_option("--state", state, "state")->check(gyrod::cli::is_member({"calibrated", "moving"}));
    CHECK(parse(members, {"wait", "--state", "nope"}).usage_error);
    CHECK_FALSE(parse(members, {"wait", "--state", "moving"}).stop);
    CHECK(state == "moving");

    App none{"tool"};
    none.require_subcommand(1);
    none.add_subcommand("watch", "stream");
    CHECK(parse(none, {}).usage_error);
    CHECK(none.chosen_subcommand().empty());

    App deep{"tool"};
    App* st = deep.add_subcommand("state", "state");
    st->add_subcommand("show", "show");
    CHECK_FALSE(parse(deep, {"state", "show"}).stop);
    CHECK(deep.chosen_subcommand() == "state");
    CHECK(st->chosen_subcommand() == "show");
}
