// System tier, configuration: the config file with file:line errors and
// flags over it, and the real-time flag.
#include <sched.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "support/gyrod_fixture.h"

using namespace gyrod;

TEST_CASE("the config file is range-checked with file:line, and flags override it", "[system][config]") {
    test::TempDir dir;
    std::ofstream(dir / "ok.conf") << "# gyrod\nsocket = " << (dir / "s")
                                   << "\ncalib-window = 2.5\nsource = sim:seed=3\n"
                                   << "source = sim:seed=4\nno-cnn = true\n";
    {
        test::Process p({GYROD_BIN, "--config", dir / "ok.conf", "--calib-window", "3", "--print-config"}, dir / "out");
        for (int i = 0; i < 100 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
        CHECK(p.stop() == 0);
    }
    const std::string out = test::read_file(dir / "out");
    INFO(out);
    const std::string conf = dir / "ok.conf";
    CHECK(out.find("\ncalib-window = 3  # command line\n") != std::string::npos);
    CHECK(out.find("\nsource = sim:seed=3  # " + conf + ":4\nsource = sim:seed=4  # " + conf + ":5\n") !=
          std::string::npos);
    CHECK(out.find("\nno-cnn = true  # " + conf + ":6\n") != std::string::npos);
    // The printed configuration is itself a config file that reads back the same.
    std::ofstream(dir / "printed.conf") << out;
    {
        test::Process p({GYROD_BIN, "--config", dir / "printed.conf", "--print-config"}, dir / "out2");
        for (int i = 0; i < 100 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
        CHECK(p.stop() == 0);
    }
    const auto values = [](std::string text) {  // without the origins, which name the new file
        for (size_t p; (p = text.find("  # ")) != std::string::npos;) text.erase(p, text.find('\n', p) - p);
        return text;
    };
    CHECK(values(test::read_file(dir / "out2")) == values(out));
    // --source on the command line replaces the file's list rather than adding to it.
    {
        test::Process p({GYROD_BIN, "--config", dir / "ok.conf", "--source", "sim:seed=9", "--print-config"},
                        dir / "out3");
        for (int i = 0; i < 100 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
        CHECK(p.stop() == 0);
    }
    const std::string out3 = test::read_file(dir / "out3");
    INFO(out3);
    CHECK(out3.find("\nsource = sim:seed=9  # command line\n") != std::string::npos);
    CHECK(out3.find("sim:seed=3") == std::string::npos);

    const std::vector<std::pair<std::string, std::string>> bad = {
        {"calib-window = 9000\n", "bad.conf:1: --calib-window: Value 9000 not in range"},
        {"# ok\n\ncolour = red\n", "bad.conf:3:"},
        {"just words\n", "bad.conf:1: expected key = value"},
        {"no-cnn = maybe\n", "bad.conf:1: no-cnn wants true or false"},
    };
    for (const auto& [text, want] : bad) {
        std::ofstream(dir / "bad.conf") << text;
        test::Process p({GYROD_BIN, "--config", dir / "bad.conf"}, dir / "err");
        for (int i = 0; i < 100 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
        CHECK(p.stop() == 1);
        INFO(test::read_file(dir / "err"));
        CHECK(test::read_file(dir / "err").find(want) != std::string::npos);
    }
}

TEST_CASE("the rt-priority flag gets SCHED_FIFO where permitted, or says why and serves on", "[system][rt]") {
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:seed=42", {"--rt-priority", "5"});
    auto c = test::connect_gyrod(dir);
    const std::string log = test::read_file(dir / "log");
    INFO(log);
    if (log.find("SCHED_FIFO priority 5") != std::string::npos) {
        CHECK(::sched_getscheduler(p->pid()) == SCHED_FIFO);
    } else {
        CHECK(log.find("SCHED_FIFO not permitted") != std::string::npos);
    }
    REQUIRE(c.send(R"({"cmd":"status"})").ok());
    auto line = c.read_line(3000);
    REQUIRE((line.ok() && *line));
    CHECK(client::line_class(**line) == "STATUS");
}

namespace {
// gyrod run to its end with argv; its exit code, its output in dir/name.
int run_gyrod(const test::TempDir& dir, std::vector<std::string> args, const std::string& name) {
    args.insert(args.begin(), GYROD_BIN);
    test::Process p(args, dir / name);
    for (int i = 0; i < 150 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    return p.stop();
}
}  // namespace

TEST_CASE("drop-ins in gyrod.conf.d are read in name order after the file, with each value's origin",
          "[system][config]") {
    test::TempDir dir;
    const std::string conf = dir / "gyrod.conf";
    std::ofstream(conf) << "source = sim:seed=3\ncalib-window = 2.5\nmax-clients = 10\n";
    std::filesystem::create_directory(conf + ".d");
    std::ofstream(conf + ".d/20-later.conf") << "calib-window = 4\n";
    std::ofstream(conf + ".d/10-phone.conf") << "source = sim:seed=4\ncalib-window = 3\n";
    std::ofstream(conf + ".d/README") << "not a drop-in: read only *.conf\n";
    std::ofstream(conf + ".d/.hidden.conf") << "colour = red\n";
    REQUIRE(run_gyrod(dir, {"--config", conf, "--max-clients", "12", "--print-config"}, "out") == 0);
    const std::string out = test::read_file(dir / "out");
    INFO(out);
    CHECK(out.find("\nsource = sim:seed=3  # " + conf + ":1\nsource = sim:seed=4  # " + conf +
                   ".d/10-phone.conf:1\n") != std::string::npos);
    CHECK(out.find("\ncalib-window = 4  # " + conf + ".d/20-later.conf:1\n") != std::string::npos);
    CHECK(out.find("\nmax-clients = 12  # command line\n") != std::string::npos);
    CHECK(out.find("\nclient-queue = 1  # default\n") != std::string::npos);

    // A bad drop-in is an error that names it, as the main file's are.
    std::ofstream(conf + ".d/30-bad.conf") << "\ncalib-window = -1\n";
    CHECK(run_gyrod(dir, {"--config", conf, "--print-config"}, "err") == 1);
    CHECK(test::read_file(dir / "err").find(conf + ".d/30-bad.conf:2: --calib-window") != std::string::npos);
    // So is a drop-in that is not a regular file.
    std::filesystem::remove(conf + ".d/30-bad.conf");
    std::filesystem::create_directory(conf + ".d/40-dir.conf");
    CHECK(run_gyrod(dir, {"--config", conf, "--print-config"}, "err2") == 1);
    INFO(test::read_file(dir / "err2"));
    CHECK(test::read_file(dir / "err2").find("40-dir.conf") != std::string::npos);
}

TEST_CASE("no source anywhere: gyrod refuses to start and names the config file, sim: only when asked",
          "[system][config]") {
    test::TempDir dir;
    const std::string conf = dir / "gyrod.conf";
    std::ofstream(conf) << "# source = iio:\n# source = sim:\ncalib-window = 2\n";
    CHECK(run_gyrod(dir, {"--config", conf, "--socket", dir / "s", "--state-dir", dir / "state"}, "err") == 1);
    const std::string err = test::read_file(dir / "err");
    INFO(err);
    CHECK(err.find("no source configured: " + conf) != std::string::npos);
    CHECK(err.find("source = sim:") != std::string::npos);
    CHECK(!std::filesystem::exists(dir / "s"));
    CHECK(run_gyrod(dir, {"--config", "/dev/null", "--socket", dir / "s"}, "err2") == 1);
    CHECK(test::read_file(dir / "err2").find("no source configured: no config file was read") != std::string::npos);
    // A reload that takes every source away is refused; the running one stays.
    std::ofstream(conf) << "source = sim:seed=2\n";
    test::Process g({GYROD_BIN, "--config", conf, "--socket", dir / "s", "--state-dir", dir / "state"}, dir / "log");
    auto c = test::connect_gyrod(dir);
    std::ofstream(conf) << "# source = sim:seed=2\n";
    REQUIRE(c.send(R"({"cmd":"reload"})").ok());
    for (int i = 0; i < 20; ++i) {
        auto line = c.read_line(1000);
        REQUIRE(line.ok());
        if (*line && client::line_class(**line) == "ERROR") {
            CHECK((*line)->find("no source configured") != std::string::npos);
            break;
        }
        REQUIRE(i < 19);
    }
    REQUIRE(c.send(R"({"cmd":"devices"})").ok());
    auto devices = c.read_line(2000);
    REQUIRE((devices.ok() && *devices));
    CHECK((*devices)->find("sim-sim0-s2") != std::string::npos);
}

TEST_CASE("gyrod --debug takes only known categories, and says which they are", "[system][config]") {
    test::TempDir dir;
    CHECK(run_gyrod(dir, {"--config", "/dev/null", "--source", "sim:", "--debug=bogus", "--print-config"}, "err") != 0);
    const std::string err = test::read_file(dir / "err");
    INFO(err);
    CHECK(err.find("unknown debug category bogus") != std::string::npos);
    CHECK(err.find("daemon, server, state, gpio, iio, phone, file, all") != std::string::npos);
    CHECK(run_gyrod(dir, {"--config", "/dev/null", "--source", "sim:", "--debug=iio,server", "--print-config"}, "ok") ==
          0);
}
