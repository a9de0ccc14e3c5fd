// System tier, gpsd-style regression: checked-in recordings replayed through
// the real gyrod binary, compared with checked-in expected output.
//
// Each fixture in tests/replay/NAME.csv is replayed twice (two boots sharing a
// state directory, so the second runs from the first one's prior). What is
// compared: the calibration state changes gyrod logs, the device's `status`
// (with the source's health: rows kept and skipped) once the recording has
// ended, and the state file gyrod leaves. Numbers match to a relative 1e-5;
// the rest must match exactly.
//
// After an intended change, regenerate and review the diff:
//   GYROD_REGENERATE=1 build/tests/system_tests "[replay]"
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "support/test_support.h"

using namespace gyrod;

namespace {

const std::string kReplayDir = std::string(GYROD_SOURCE_DIR) + "/tests/replay";

std::string fmt_num(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.9g", v);
    return b;
}

std::string fmt_vec(const nlohmann::json& a) {
    std::string s = "[";
    for (size_t i = 0; i < a.size(); ++i) {
        if (i) s += ' ';
        s += fmt_num(a[i].get<double>());
    }
    s += ']';
    return s;
}

// One boot: gyrod replays `csv` as fast as it reads, then reports.
std::vector<std::string> replay_boot(const test::TempDir& dir, const std::string& csv, int boot) {
    const std::string log_path = dir / ("log" + std::to_string(boot));
    // --debug=daemon: the repeated moving/tracking changes go to debug, and every change is compared.
    test::Process gyrod({GYROD_BIN, "--source", "file:" + csv + ",speed=0", "--socket", dir / "s", "--state-dir",
                         dir / "state", "--config", "/dev/null", "--debug=daemon"},
                        log_path);
    auto c = test::connect_when_up(dir / "s");
    INFO(test::read_file(log_path));
    REQUIRE(c.ok());
    REQUIRE(c->read_line(3000).ok());  // VERSION
    // The whole recording is read before status is asked.
    for (int i = 0; i < 400 && test::read_file(log_path).find("end of recording") == std::string::npos; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    REQUIRE(test::read_file(log_path).find("end of recording") != std::string::npos);
    REQUIRE(c->send(R"({"cmd":"status"})").ok());
    auto line = c->read_line(3000);
    REQUIRE((line.ok() && *line));
    const auto status = nlohmann::json::parse(**line);
    REQUIRE(gyrod.stop() == 0);

    std::vector<std::string> out = {"boot " + std::to_string(boot)};
    // "gyrod: info: DEVICE: FROM -> TO (bias [...] rad/s, sigma S, still T s)" (or debug)
    std::istringstream log(test::read_file(log_path));
    for (std::string l; std::getline(log, l);)
        if (l.find(" -> ") != std::string::npos && l.find("(bias [") != std::string::npos) {
            const size_t dev_end = l.find(": ", std::string("gyrod: info: ").size());
            REQUIRE(dev_end != std::string::npos);
            out.push_back("  state " + l.substr(dev_end + 2));
        }
    REQUIRE(status["devices"].size() == 1);
    const auto& d = status["devices"][0];
    out.push_back("  status state=" + d["state"].get<std::string>() + " method=" + d["method"].get<std::string>() +
                  " samples=" + std::to_string(d["samples"].get<uint64_t>()) +
                  " gaps=" + std::to_string(d["gaps"].get<uint64_t>()) +
                  " nonfinite=" + std::to_string(d["nonfinite"].get<uint64_t>()) +
                  " rejected=" + std::to_string(d["rejected"].get<uint64_t>()) + " rate_measured_hz=" +
                  fmt_num(d["rate_measured_hz"].get<double>()) + " still_s=" + fmt_num(d["still_s"].get<double>()));
    out.push_back("  status bias=" + fmt_vec(d["bias"]) + " bias_sigma=" + fmt_vec(d["bias_sigma"]));
    std::string health = "  health";
    for (const auto& [key, value] : d["source_health"].items())
        health += " " + key + "=" + (value.is_number() ? fmt_num(value.get<double>()) : value.dump());
    out.push_back(health);
    const std::string state_path = dir / ("state/" + d["device"].get<std::string>() + ".state");
    const auto st = nlohmann::json::parse(test::read_file(state_path));
    out.push_back("  state-file method=" + st["method"].get<std::string>() + " still_s=" +
                  fmt_num(st["still_s"].get<double>()) + " history=" + std::to_string(st["history"].size()));
    out.push_back("  state-file bias=" + fmt_vec(st["bias_rad_s"]) + " sigma=" + fmt_vec(st["sigma_rad_s"]));
    return out;
}

std::vector<std::string> split_words(const std::string& line) {
    std::vector<std::string> w;
    std::string cur;
    for (char ch : line) {
        if (ch == ' ' || ch == '[' || ch == ']' || ch == '(' || ch == ')' || ch == ',' || ch == '=') {
            if (!cur.empty()) w.push_back(cur);
            cur.clear();
            if (ch != ' ') w.emplace_back(1, ch);
        } else {
            cur += ch;
        }
    }
    if (!cur.empty()) w.push_back(cur);
    return w;
}

// Words equal, or both numbers within a relative 1e-5 (absolute 1e-9).
bool same_line(const std::string& want, const std::string& got) {
    const auto a = split_words(want), b = split_words(got);
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i) {
        if (a[i] == b[i]) continue;
        char *ea = nullptr, *eb = nullptr;
        const double x = std::strtod(a[i].c_str(), &ea), y = std::strtod(b[i].c_str(), &eb);
        if (*ea != '\0' || *eb != '\0' || ea == a[i].c_str() || eb == b[i].c_str()) return false;
        if (std::fabs(x - y) > 1e-9 + 1e-5 * std::max(std::fabs(x), std::fabs(y))) return false;
    }
    return true;
}

}  // namespace

TEST_CASE("replay: checked-in recordings through gyrod match their expected output", "[replay]") {
    const bool regenerate = std::getenv("GYROD_REGENERATE") != nullptr;
    for (const char* name : {"still-move-still", "xsens-quirks"}) {
        DYNAMIC_SECTION(name) {
            test::TempDir dir;
            const std::string csv = kReplayDir + "/" + name + ".csv";
            const std::string expected_path = kReplayDir + "/" + name + ".expected";
            std::vector<std::string> got = {std::string("# ") + name +
                                            ".csv replayed through gyrod twice (file:...,speed=0); see "
                                            "tests/system/test_gyrod_replay.cpp"};
            for (int boot = 1; boot <= 2; ++boot)
                for (auto& l : replay_boot(dir, csv, boot)) got.push_back(std::move(l));
            if (regenerate) {
                std::ofstream f(expected_path);
                for (const auto& l : got) f << l << "\n";
                REQUIRE(f.good());
                WARN("regenerated " << expected_path);
                continue;
            }
            std::ifstream f(expected_path);
            INFO("no " << expected_path << "; run with GYROD_REGENERATE=1");
            REQUIRE(f.good());
            std::vector<std::string> want;
            for (std::string l; std::getline(f, l);) want.push_back(l);
            std::string got_text;
            for (const auto& l : got) got_text += l + "\n";
            INFO("gyrod produced:\n" << got_text);
            REQUIRE(want.size() == got.size());
            for (size_t i = 0; i < want.size(); ++i) {
                INFO("line " << i + 1 << "\n  expected: " << want[i] << "\n  got:      " << got[i]);
                CHECK(same_line(want[i], got[i]));
            }
        }
    }
}

TEST_CASE("a file: replay that ends says so (state ended, a DEVICE event), and loop=1 repeats it", "[system][replay]") {
    const std::string csv = kReplayDir + "/still-move-still.csv";  // 8 s at 100 Hz
    SECTION("once") {
        test::TempDir dir;
        auto p = test::start_gyrod(dir, "file:" + csv + ",speed=4", {"--config", "/dev/null"});
        auto c = test::connect_gyrod(dir);
        REQUIRE(c.send(R"({"cmd":"watch"})").ok());
        std::string ended;
        for (int i = 0; i < 20000 && ended.empty(); ++i) {
            auto line = c.read_line(10000);
            REQUIRE(line.ok());
            REQUIRE(*line);
            if (client::line_class(**line) == "DEVICE" && (*line)->find("\"ended\"") != std::string::npos)
                ended = **line;
        }
        INFO(test::read_file(dir / "log"));
        REQUIRE(!ended.empty());
        const auto e = nlohmann::json::parse(ended);
        CHECK(e["device"] == "file-still-move-still.csv");
        REQUIRE(c.send(R"({"cmd":"status"})").ok());
        nlohmann::json s;
        for (int i = 0; i < 50 && s.is_null(); ++i) {
            auto line = c.read_line(2000);
            REQUIRE((line.ok() && *line));
            if (client::line_class(**line) == "STATUS") s = nlohmann::json::parse(**line);
        }
        INFO(s.dump());
        CHECK(s["devices"][0]["state"] == "ended");
        CHECK(s["devices"][0]["source_health"]["connected"] == false);
        CHECK(s["devices"][0]["source_health"]["last_error"] == "the recording ended");
        CHECK(s["devices"][0]["bias_sigma"].is_array());  // the calibration it reached is still reported
        // And gyroctl wait knows it cannot get there any more.
        CHECK(test::run_tool(
                  {std::string(GYROD_TOOLS_DIR) + "/gyroctl", "--socket", dir / "s", "wait", "--timeout", "20"},
                  dir / "wait") == 1);
        CHECK(test::read_file(dir / "wait").find("has ended") != std::string::npos);
    }
    SECTION("loop=1") {
        test::TempDir dir;
        auto p = test::start_gyrod(dir, "file:" + csv + ",speed=8,loop=1", {"--config", "/dev/null"});
        auto c = test::connect_gyrod(dir);
        double loops = 0;
        for (int i = 0; i < 100 && loops < 2; ++i) {
            std::this_thread::sleep_for(std::chrono::milliseconds(200));
            REQUIRE(c.send(R"({"cmd":"status"})").ok());
            for (;;) {
                auto line = c.read_line(2000);
                REQUIRE((line.ok() && *line));
                if (client::line_class(**line) != "STATUS") continue;
                const auto s = nlohmann::json::parse(**line);
                CHECK(s["devices"][0]["state"] != "ended");
                loops = s["devices"][0]["source_health"].value("loops_played", 0.0);
                break;
            }
        }
        CHECK(loops >= 2);
    }
}

TEST_CASE("a device without data has no bias and no sigma (null), not a sigma of 0", "[system][replay]") {
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "serial:" + (dir / "not-yet") + ",format=hyperimu", {"--config", "/dev/null"});
    auto c = test::connect_gyrod(dir);
    REQUIRE(c.send(R"({"cmd":"status"})").ok());
    auto line = c.read_line(3000);
    REQUIRE((line.ok() && *line));
    const auto s = nlohmann::json::parse(**line);
    INFO(s.dump());
    CHECK(s["devices"][0]["state"] == "no-data");
    CHECK(s["devices"][0]["bias"].is_null());
    CHECK(s["devices"][0]["bias_sigma"].is_null());
    CHECK(s["devices"][0]["noise_density_rad_s_sqrt_hz"].is_null());
    CHECK(s["devices"][0]["bias_instability_rad_s"].is_null());
    CHECK(s["devices"][0]["bias_instability_from"].is_null());
    CHECK(s["devices"][0]["rrw_rad_s_sqrt_s"].is_null());
    CHECK(s["devices"][0]["rrw_from"].is_null());
    CHECK(s["devices"][0]["settling"].is_null());
    // The library reads it as unknown: an infinite sigma.
    auto client = client::Client::connect(dir / "s");
    REQUIRE(client.ok());
    auto st = client->status();
    REQUIRE(st.ok());
    CHECK(std::isinf(st->devices[0].bias_sigma[0]));
}
