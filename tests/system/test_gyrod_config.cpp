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
    CHECK(out.find("\ncalib-window = 3\n") != std::string::npos);
    CHECK(out.find("\nsource = sim:seed=3\nsource = sim:seed=4\n") != std::string::npos);
    CHECK(out.find("\nno-cnn = true\n") != std::string::npos);
    // The printed configuration is itself a config file that reads back the same.
    std::ofstream(dir / "printed.conf") << out;
    {
        test::Process p({GYROD_BIN, "--config", dir / "printed.conf", "--print-config"}, dir / "out2");
        for (int i = 0; i < 100 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
        CHECK(p.stop() == 0);
    }
    CHECK(test::read_file(dir / "out2") == out);
    // --source on the command line replaces the file's list rather than adding to it.
    {
        test::Process p({GYROD_BIN, "--config", dir / "ok.conf", "--source", "sim:seed=9", "--print-config"},
                        dir / "out3");
        for (int i = 0; i < 100 && p.running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
        CHECK(p.stop() == 0);
    }
    const std::string out3 = test::read_file(dir / "out3");
    INFO(out3);
    CHECK(out3.find("\nsource = sim:seed=9\n") != std::string::npos);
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
