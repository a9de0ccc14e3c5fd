// Protocol v1: request parsing and the per-sample RATE record.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "daemon/protocol.h"

using namespace gyrod;

TEST_CASE("requests parse, and bad ones explain themselves", "[protocol]") {
    auto w = parse_request(R"({"cmd":"watch","rate":10,"raw":true,"device":"d"})");
    REQUIRE(w);
    CHECK(w->cmd == Command::Watch);
    CHECK(w->rate_hz == 10);
    CHECK(w->raw);
    CHECK(w->device == "d");
    auto bad = parse_request("{not json");
    CHECK_FALSE(bad);
    CHECK(bad.error().message == "malformed JSON request");
    bad = parse_request(R"({"cmd":"dance"})");
    CHECK_FALSE(bad);
    CHECK(bad.error().message.find("unknown command") != std::string::npos);
    CHECK_FALSE(parse_request(R"({"cmd":"watch","rate":"fast"})"));
    bad = parse_request(R"({"cmd":"watch","colour":1})");
    CHECK_FALSE(bad);
    CHECK(bad.error().message.find("unknown option") != std::string::npos);
    CHECK_FALSE(parse_request(R"([1,2])"));
}

TEST_CASE("RATE records format without allocation into a fixed buffer", "[protocol]") {
    RateRecord r;
    const std::string dev = json_quote("sim-a");
    r.device_json = dev;
    r.seq = 42;
    r.t_ns = 123456789;
    r.gyro_rad_s = Vec3(1e-3, -2e-3, 3e-3);
    r.raw_rad_s = Vec3(1, 2, 3);
    r.bias_rad_s = Vec3(0.01, 0.02, 0.03);
    r.sigma_rad_s = Vec3::Constant(1e-4);
    r.state = "calibrated";
    char buf[512];
    const size_t n = format_rate_prefix(buf, sizeof buf, r, true);
    REQUIRE(n > 0);
    const std::string line = std::string(buf, n) + "}";
    auto j = nlohmann::json::parse(line);
    CHECK(j["class"] == "RATE");
    CHECK(j["seq"] == 42);
    CHECK(j["gyro"][1].get<double>() == Approx(-2e-3));
    CHECK(j["raw"][2].get<double>() == Approx(3));
    CHECK(format_rate_prefix(buf, 40, r, false) == 0);  // too small: refused, not truncated
}

TEST_CASE("a key given twice, and a watch rate out of range, are errors that say so", "[protocol]") {
    auto bad = parse_request(R"({"cmd":"watch","rate":10,"rate":20})");
    REQUIRE_FALSE(bad);
    CHECK(bad.error().message == "\"rate\" is given twice");
    bad = parse_request(R"({"cmd":"status","cmd":"reload"})");
    REQUIRE_FALSE(bad);
    CHECK(bad.error().message == "\"cmd\" is given twice");
    for (const char* rate : {"1e-12", "0.001", "-1", "1e6", "1e308"}) {
        INFO(rate);
        bad = parse_request(std::string(R"({"cmd":"watch","rate":)") + rate + "}");
        REQUIRE_FALSE(bad);
        CHECK(bad.error().message.find("\"rate\" must be 0") == 0);
    }
    for (const char* rate : {"0", "0.01", "100000"}) {
        INFO(rate);
        CHECK(parse_request(std::string(R"({"cmd":"watch","rate":)") + rate + "}"));
    }
}

TEST_CASE("state, forget and import requests parse, and an import needs a state object", "[protocol][state]") {
    auto st = parse_request(R"({"cmd":"state","device":"d"})");
    REQUIRE(st);
    CHECK(st->cmd == Command::State);
    CHECK(st->device == "d");
    auto fg = parse_request(R"({"cmd":"forget"})");
    REQUIRE(fg);
    CHECK(fg->cmd == Command::Forget);
    CHECK(fg->device.empty());
    auto im = parse_request(R"({"cmd":"import","device":"d","state":{"bias_rad_s":[0,0,0]}})");
    REQUIRE(im);
    CHECK(im->cmd == Command::Import);
    CHECK(nlohmann::json::parse(im->state_json)["bias_rad_s"].size() == 3);
    auto bad = parse_request(R"({"cmd":"import"})");
    REQUIRE_FALSE(bad);
    CHECK(bad.error().message == "import needs a \"state\" object");
    bad = parse_request(R"({"cmd":"import","state":[1]})");
    REQUIRE_FALSE(bad);
    CHECK(bad.error().message.find("must be an object") != std::string::npos);
    CHECK_FALSE(parse_request(R"({"cmd":"state","state":{}})"));  // only import takes one

    StoredState none{"d", "/var/lib/gyrod/d.state", "", "no stored state (new device)"};
    const auto line = nlohmann::json::parse(state_line(std::span(&none, 1)));
    CHECK(line["class"] == "STATE");
    CHECK(line["devices"][0]["state"].is_null());
    CHECK(line["devices"][0]["message"] == "no stored state (new device)");
    StoredState some{"d", "/f", R"({"bias_rad_s":[1,2,3]})", ""};
    const auto imported = nlohmann::json::parse(import_line(some));
    CHECK(imported["class"] == "IMPORT");
    CHECK(imported["state"]["bias_rad_s"][2] == 3);
    const auto forgot = nlohmann::json::parse(forget_line(std::span(&some, 1)));
    CHECK(forgot["devices"][0]["moved_to"] == "/f");
}
