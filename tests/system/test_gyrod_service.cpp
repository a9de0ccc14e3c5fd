// System tier, gyrod as a service that never takes itself down: devices that
// come and go, reload, a journal-sized log, and waiting for calibration.
#include <signal.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "support/gyrod_fixture.h"

using namespace gyrod;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

namespace {
json device_of(const json& status, const std::string& id) {
    for (const auto& d : status["devices"])
        if (d["device"] == id) return d;
    return json();
}

// Waits until `pred(status)` holds; returns the last status.
template <class Pred>
json wait_status(client::Connection& c, double seconds, Pred pred) {
    json s;
    const auto until = Clock::now() + std::chrono::duration<double>(seconds);
    do {
        s = test::status_json(c);
        if (pred(s)) return s;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    } while (Clock::now() < until);
    return s;
}

const std::string kFixture = std::string(GYROD_SOURCE_DIR) + "/tests/replay/still-move-still.csv";
}  // namespace

TEST_CASE("a source that is not there at start is listed no-data with the reason, and calibrates once it appears",
          "[system][service]") {
    test::TempDir dir;
    const std::string rec = dir / "later.csv";
    auto p = test::start_gyrod(dir, "file:" + rec + ",speed=4", {"--config", "/dev/null"});
    auto c = test::connect_gyrod(dir);  // up (and READY) without the device
    auto s = test::status_json(c);
    auto d = device_of(s, "file-later.csv");
    INFO(s.dump());
    REQUIRE(d.is_object());
    CHECK(d["state"] == "no-data");
    CHECK(d["source_health"]["connected"] == false);
    CHECK(d["source_health"]["last_error"].get<std::string>().find(rec) != std::string::npos);
    CHECK(test::read_file(dir / "log").find("cannot start file:" + rec) != std::string::npos);
    std::filesystem::copy_file(kFixture, rec);
    s = wait_status(c, 15, [](const json& st) { return device_of(st, "file-later.csv")["state"] == "calibrated"; });
    INFO(s.dump() << test::read_file(dir / "log"));
    CHECK(device_of(s, "file-later.csv")["state"] == "calibrated");
    CHECK(p->running());
}

TEST_CASE("a bad source URI is still fatal at startup, with its message", "[system][service]") {
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:colour=red", {"--config", "/dev/null"});
    for (int i = 0; i < 100 && p->running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    CHECK(p->stop() == 1);
    CHECK(test::read_file(dir / "log").find("unknown key 'colour'") != std::string::npos);
}

TEST_CASE(
    "SIGHUP reloads: sources added, removed and restarted, while unchanged devices keep clients, calibration and seq",
    "[system][service][reload]") {
    test::TempDir dir;
    const std::string conf = dir / "gyrod.conf";
    auto write_conf = [&](const std::string& sources) {
        std::ofstream(conf) << "socket = " << (dir / "s") << "\nstate-dir = " << (dir / "state") << "\n" << sources;
    };
    write_conf("source = sim:seed=61\nsource = sim:seed=62\nsource = sim:seed=63\n");
    test::Process p({GYROD_BIN, "--config", conf}, dir / "log");
    auto c = test::connect_gyrod(dir);
    auto watcher = test::connect_gyrod(dir);
    REQUIRE(watcher.send(R"({"cmd":"watch","device":"sim-sim0-s61"})").ok());
    auto calibrated =
        wait_status(c, 15, [](const json& st) { return device_of(st, "sim-sim0-s61")["state"] == "calibrated"; });
    REQUIRE(device_of(calibrated, "sim-sim0-s61")["state"] == "calibrated");
    const uint64_t samples_before = device_of(calibrated, "sim-sim0-s61")["samples"].get<uint64_t>();
    // The watcher is caught up and sees 61 calibrated before the reload.
    uint64_t last_seq = 0;
    for (bool seen = false; !seen;) {
        auto line = watcher.read_line(2000);
        REQUIRE((line.ok() && *line));
        if (auto r = client::parse_rate(**line)) {
            last_seq = r->seq;
            seen = r->state == "calibrated";
        }
    }

    // 61 unchanged, 62 restarted at another rate, 63 removed, 64 added.
    write_conf("source = sim:seed=61\nsource = sim:seed=62,rate=400\nsource = sim:seed=64\n");
    ::kill(p.pid(), SIGHUP);
    auto after = wait_status(c, 10, [](const json& st) { return device_of(st, "sim-sim0-s64").is_object(); });
    INFO(after.dump() << test::read_file(dir / "log"));
    CHECK(device_of(after, "sim-sim0-s63").is_null());
    CHECK(device_of(after, "sim-sim0-s62")["rate_hz"] == 400.0);
    CHECK(device_of(after, "sim-sim0-s61")["samples"].get<uint64_t>() >= samples_before);  // not started over
    CHECK(test::read_file(dir / "log").find("reload (SIGHUP): 1 added, 1 removed, 1 restarted, 1 unchanged") !=
          std::string::npos);
    // The watcher of 61 stayed connected, its sequence unbroken, its device calibrated throughout.
    int lines = 0;
    std::set<std::string> states;
    const auto t0 = Clock::now();
    while (Clock::now() - t0 < std::chrono::seconds(2)) {
        auto line = watcher.read_line(500);
        REQUIRE(line.ok());
        if (!*line) continue;
        auto r = client::parse_rate(**line);
        if (!r) continue;
        CHECK(r->seq == last_seq + 1);
        ++lines;
        last_seq = r->seq;
        states.insert(r->state);
    }
    CHECK(lines > 100);
    CHECK(states.count("prior") == 0);
    CHECK(states.count("calibrating") == 0);

    // An invalid file is refused with file:line, and the running configuration stays.
    std::ofstream(conf, std::ios::app) << "calib-window = 9000\n";
    const std::string reply = test::request_reply(c, R"({"cmd":"reload"})", "ERROR");
    CHECK(reply.find("reload refused") != std::string::npos);
    CHECK(reply.find(conf + ":6:") != std::string::npos);
    CHECK(test::read_file(dir / "log").find("the running configuration stays") != std::string::npos);
    CHECK(device_of(test::status_json(c), "sim-sim0-s64").is_object());
    CHECK(p.running());
}

TEST_CASE("a reload adds, removes and restarts virtual devices, and one left as it was keeps its clients and seq",
          "[system][service][reload]") {
    test::TempDir dir;
    const std::string conf = dir / "gyrod.conf";
    auto write_conf = [&](const std::string& rest) {
        std::ofstream(conf) << "socket = " << (dir / "s") << "\nstate-dir = " << (dir / "state")
                            << "\nsource = sim:device=a,seed=1\nsource = sim:device=b,seed=2\n"
                               "source = sim:device=c,seed=3\n"
                            << rest;
    };
    write_conf("virtual = keep=sim-a-s1,sim-c-s3\nvirtual = arr=sim-a-s1,sim-b-s2\nvirtual = gone=sim-b-s2,sim-c-s3\n");
    test::Process p({GYROD_BIN, "--config", conf}, dir / "log");
    auto c = test::connect_gyrod(dir);
    auto keep = test::connect_gyrod(dir), gone = test::connect_gyrod(dir);
    REQUIRE(keep.send(R"({"cmd":"watch","device":"keep"})").ok());
    REQUIRE(gone.send(R"({"cmd":"watch","device":"gone"})").ok());
    uint64_t last_seq = 0;
    for (int n = 0; n < 50;) {
        auto line = keep.read_line(2000);
        REQUIRE((line.ok() && *line));
        if (auto r = client::parse_rate(**line)) last_seq = r->seq, ++n;
    }

    write_conf(
        "virtual = keep=sim-a-s1,sim-c-s3\nvirtual = arr=sim-a-s1,sim-b-s2,sim-c-s3\nvirtual = "
        "fresh=sim-a-s1,sim-b-s2\n");
    const json r = json::parse(test::request_reply(c, R"({"cmd":"reload"})", "RELOAD"));
    INFO(r.dump());
    CHECK(r["added"] == json::array({"fresh"}));
    CHECK(r["removed"] == json::array({"gone"}));
    CHECK(r["restarted"] == json::array({"arr"}));
    CHECK(std::count(r["unchanged"].begin(), r["unchanged"].end(), "keep") == 1);
    CHECK(r["needs_restart"].empty());
    const json st = wait_status(c, 5, [](const json& s) { return device_of(s, "fresh").is_object(); });
    INFO(st.dump());
    CHECK(device_of(st, "gone").is_null());
    CHECK(device_of(st, "arr")["members"].size() == 3);
    CHECK(device_of(st, "fresh")["members"].size() == 2);
    // The unchanged array's watcher: its sequence unbroken across the reload.
    for (int n = 0; n < 50;) {
        auto line = keep.read_line(2000);
        REQUIRE((line.ok() && *line));
        auto rate = client::parse_rate(**line);
        if (!rate) continue;
        CHECK(rate->seq == last_seq + 1);
        last_seq = rate->seq;
        ++n;
    }
    // The removed one's watcher is told.
    bool told = false;
    for (int i = 0; i < 2000 && !told; ++i) {
        auto line = gone.read_line(2000);
        REQUIRE((line.ok() && *line));
        told = client::line_class(**line) == "DEVICE" && (*line)->find("removed by a reload") != std::string::npos;
    }
    CHECK(told);

    // A changed fault threshold restarts every array.
    std::ofstream(conf, std::ios::app) << "array-fault-sigmas = 9\n";
    const json again = json::parse(test::request_reply(c, R"({"cmd":"reload"})", "RELOAD"));
    INFO(again.dump());
    CHECK(again["restarted"].size() == 3);
    CHECK(again["needs_restart"].empty());
    CHECK(p.running());
}

TEST_CASE("gyroctl reload applies a changed config and says what changed", "[system][service][reload]") {
    test::TempDir dir;
    const std::string conf = dir / "gyrod.conf";
    std::ofstream(conf) << "socket = " << (dir / "s") << "\nstate-dir = " << (dir / "state")
                        << "\nsource = sim:seed=65\n";
    test::Process p({GYROD_BIN, "--config", conf}, dir / "log");
    { auto c = test::connect_gyrod(dir); }
    std::ofstream(conf, std::ios::app) << "source = sim:seed=66\nmax-clients = 5\n";
    const std::string out = dir / "reload.out";
    CHECK(test::run_tool({std::string(GYROD_TOOLS_DIR) + "/gyroctl", "--socket", dir / "s", "--json", "reload"}, out) ==
          0);
    const std::string text = test::read_file(out);
    INFO(text);
    CHECK(text.find("\"class\":\"RELOAD\"") != std::string::npos);
    CHECK(text.find("sim-sim0-s66") != std::string::npos);
    CHECK(text.find("max-clients") != std::string::npos);  // needs a restart, and says so
}

TEST_CASE("moving and tracking changes are logged at most once per 10 s at info, all of them at debug",
          "[system][service][log]") {
    // Short turns and rests: a dozen changes into moving and tracking in 6 s.
    std::string scenario = "still:2";
    for (int i = 0; i < 6; ++i) scenario += "+rotate:0.3:0.8:z+still:0.4";
    scenario += "+still:1e9";
    for (const bool debug : {false, true}) {
        test::TempDir dir;
        std::vector<std::string> extra = {"--config", "/dev/null"};
        if (debug) extra.push_back("--debug=daemon");
        auto p = test::start_gyrod(dir, "sim:seed=67,scenario=" + scenario, extra);
        { auto c = test::connect_gyrod(dir); }
        std::this_thread::sleep_for(std::chrono::seconds(7));
        REQUIRE(p->stop() == 0);
        const std::string log = test::read_file(dir / "log");
        int info = 0, dbg = 0;
        std::istringstream lines(log);
        for (std::string l; std::getline(lines, l);) {
            if (l.find("-> moving") == std::string::npos && l.find("-> tracking") == std::string::npos) continue;
            ++(l.rfind("gyrod: debug:", 0) == 0 ? dbg : info);
        }
        INFO(log);
        CHECK(info <= 2);  // 7 s: the first change, and perhaps one more after 10 s
        CHECK(info >= 1);
        if (debug)
            CHECK(info + dbg >= 8);
        else
            CHECK(dbg == 0);
        CHECK(log.find("-> calibrated") != std::string::npos);  // calibration results stay at info
    }
}

TEST_CASE("gyroctl: one exit-code table for every subcommand, text by default and only JSON with --json",
          "[system][service][wait]") {
    const std::string gyroctl = std::string(GYROD_TOOLS_DIR) + "/gyroctl";
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:seed=68", {"--config", "/dev/null"});
    { auto c = test::connect_gyrod(dir); }
    int n = 0;
    // Runs gyroctl on this gyrod; its exit code, and its stdout and stderr in `out`.
    std::string out;
    auto run = [&](std::vector<std::string> args, double timeout_s = 30) {
        args.insert(args.begin(), {gyroctl, "--socket", dir / "s"});
        const std::string log = dir / ("run" + std::to_string(++n));
        const int code = test::run_tool(args, log, timeout_s);
        out = test::read_file(log);
        return code;
    };
    const auto t0 = Clock::now();
    CHECK(run({"wait", "--state", "calibrated", "--timeout", "20"}) == 0);
    CHECK(std::chrono::duration<double>(Clock::now() - t0).count() < 15);
    CHECK(run({"wait", "--device", "sim-sim0-s68", "--timeout", "5"}) == 0);

    // 1: the condition is not met. An unknown device fails at once, for wait as for watch.
    const auto t1 = Clock::now();
    CHECK(run({"wait", "--device", "nope", "--timeout", "20"}) == 1);
    CHECK(std::chrono::duration<double>(Clock::now() - t1).count() < 10);
    CHECK(run({"watch", "--device", "nope", "--count", "1"}) == 1);
    CHECK(run({"recalibrate", "--device", "nope"}) == 1);
    // 2: no gyrod there.
    CHECK(test::run_tool({gyroctl, "--socket", dir / "nothing-here", "wait", "--timeout", "1"}, dir / "w4") == 2);
    CHECK(test::run_tool({gyroctl, "--socket", dir / "nothing-here", "status"}, dir / "w5") == 2);
    // 64: usage, before anything is asked of gyrod.
    for (const std::vector<std::string>& bad : std::vector<std::vector<std::string>>{{"wait", "--state", "bogus"},
                                                                                     {"watch", "--rate", "-3"},
                                                                                     {"watch", "--rate", "nan"},
                                                                                     {"watch", "--count", "-1"},
                                                                                     {"watch", "--count", "0"},
                                                                                     {"wait", "--timeout", "-1"},
                                                                                     {"frobnicate"}}) {
        const auto t = Clock::now();
        INFO(bad[0] << " " << (bad.size() > 1 ? bad[1] + " " + bad[2] : ""));
        CHECK(run(bad) == 64);
        CHECK(std::chrono::duration<double>(Clock::now() - t).count() < 5);
    }

    // Text without --json: no raw JSON, and a status that counts in words.
    CHECK(run({"devices"}) == 0);
    CHECK(out.rfind("DEVICE ", 0) == 0);
    CHECK(out.find("sim-sim0-s68") != std::string::npos);
    CHECK(out.find('{') == std::string::npos);
    CHECK(run({"recalibrate"}) == 0);
    CHECK(out == "recalibrating sim-sim0-s68\n");
    CHECK(run({"status"}) == 0);
    CHECK(out.find(" 1 client,") != std::string::npos);
    CHECK(run({"watch", "--raw", "--count", "3"}) == 0);
    CHECK(out.find("raw [") != std::string::npos);
    CHECK(out.find("rad/s  bias") == std::string::npos);  // one unit per line: mrad/s

    // --json: exactly the answer, every line of it JSON.
    for (const std::vector<std::string>& cmd :
         std::vector<std::vector<std::string>>{{"status"}, {"devices"}, {"watch", "--count", "3"}, {"wait"}}) {
        std::vector<std::string> args = {"--json"};
        args.insert(args.end(), cmd.begin(), cmd.end());
        INFO(cmd[0]);
        CHECK(run(args) == 0);
        INFO(out);
        std::istringstream lines(out);
        int count = 0;
        for (std::string line; std::getline(lines, line); ++count) {
            const auto j = nlohmann::json::parse(line, nullptr, false);
            CHECK(j.is_object());
            CHECK(j.value("class", "") != "VERSION");
        }
        CHECK(count >= 1);
    }
    // state export --json is a file that state import takes back.
    bool exported = false;
    for (int i = 0; i < 50 && !exported; ++i) {
        exported = run({"--json", "state", "export", "--device", "sim-sim0-s68"}) == 0;
        if (!exported) std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    REQUIRE(exported);
    std::ofstream(dir / "f.json") << out;
    CHECK(nlohmann::json::parse(out, nullptr, false).is_object());
    CHECK(run({"state", "import", dir / "f.json"}) == 0);
    std::ofstream(dir / "bad.json") << "[1, 2]";
    CHECK(run({"state", "import", dir / "bad.json"}) == 65);
    CHECK(run({"state", "import", dir / "missing.json"}) == 66);

    test::TempDir moving;
    auto m = test::start_gyrod(moving, "sim:seed=69,scenario=rotate:1000:0.5:z", {"--config", "/dev/null"});
    { auto c = test::connect_gyrod(moving); }
    const auto t2 = Clock::now();
    CHECK(test::run_tool({gyroctl, "--socket", moving / "s", "wait", "--timeout", "1.5"}, moving / "w5") == 1);
    CHECK(std::chrono::duration<double>(Clock::now() - t2).count() >= 1.4);
    INFO(test::read_file(moving / "w5"));
    CHECK(test::read_file(moving / "w5").find("timed out") != std::string::npos);
}
