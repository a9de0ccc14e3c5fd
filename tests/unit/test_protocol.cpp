// Protocol v1: request parsing and the per-sample RATE record.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "daemon/device.h"
#include "daemon/protocol.h"
#include "daemon/record_queue.h"
#include "model/base/text.h"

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

TEST_CASE("duplicate keys are errors at every depth, and no text gyrod sends can throw", "[protocol]") {
    auto r = parse_request(R"({"cmd":"import","state":{"bias_rad_s":[0,0,0],"bias_rad_s":[1,1,1]}})");
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().message.find("given twice") != std::string::npos);
    auto deep = parse_request(R"({"cmd":"import","state":{"history":[{"a":1,"a":2}]}})");
    REQUIRE_FALSE(deep.ok());
    CHECK(parse_request(R"({"cmd":"import","state":{"history":[{"a":1},{"a":2}]}})").ok());  // siblings may repeat
    const std::string latin1 = "\xe9t\xe9";
    const std::string e = error_line("bad key '" + latin1 + "'");
    CHECK(e.find("\xef\xbf\xbd") != std::string::npos);
    CHECK(json_quote(latin1) == "\"\xef\xbf\xbdt\xef\xbf\xbd\"");
    CHECK_NOTHROW(device_line(latin1, "no-data", latin1));
}

TEST_CASE("any device id becomes one that every RATE record fits, with the worst numbers", "[protocol]") {
    for (const std::string& raw : {std::string(1000, '"'), std::string(1000, '\x01'), std::string(500, '\xe9'),
                                   std::string("\xc3\xa9", 2) + std::string(400, 'x'), std::string("short")}) {
        const std::string id = normalize_device_id(raw);
        const std::string id_json = json_quote(id);
        INFO(id_json);
        CHECK(id_json.size() <= kMaxDeviceIdJsonBytes);
        CHECK(is_valid_utf8(id));
        CHECK(normalize_device_id(raw + "!") != id);  // two long ids stay apart
        BiasEstimate e;
        e.bias_rad_s = Vec3::Constant(-1.23456789e-300);
        e.sigma_rad_s = Vec3::Constant(-1.2345e-300);
        e.state = CalState::WaitingStill;
        // Every field there, at its longest: accel, temperature, the longest frame.
        const std::string frame_json = json_quote(std::string(kMaxFrameBytes, '/'));
        RateInput in;
        in.device_json = id_json;
        in.frame_json = frame_json;
        in.seq = ~0ull;
        in.t_ns = INT64_MIN;
        in.raw_rad_s = Vec3::Constant(-9.87654321e-300);
        in.noise_rad_s = -1.2345e-300;
        in.has_accel = in.has_temp = true;
        in.accel_m_s2 = Vec3::Constant(-9.87654321e-300);
        in.temp_c = -1.23456789e-300;
        const RateRecord rec = make_rate_record(in, e);
        char slot[kRecordBytes];
        const size_t n = format_rate_prefix(slot, kRecordBytes - 48, rec, true);
        REQUIRE(n > 0);
        CHECK(finish_rate_line(slot, n, kRecordBytes, true, ~0ull) <= kRecordBytes);
    }
}

TEST_CASE("a device's noise density: told as told, remembered from its state as remembered", "[daemon][noise]") {
    DaemonOptions opt;
    DeviceState stored;
    stored.gyro_noise_density_rad_s_sqrt_hz = 1e-3;
    SourceNoise none;
    const CalibratorOptions from_state = calibrator_options_for(opt, none, 100.0, &stored);
    CHECK(from_state.stationarity.gyro_noise_rad_s == Approx(1e-2));
    CHECK(from_state.stationarity.gyro_noise_remembered);
    SourceNoise sim;
    sim.gyro_noise_density_rad_s_sqrt_hz = 2e-3;
    const CalibratorOptions from_source = calibrator_options_for(opt, sim, 100.0, &stored);
    CHECK(from_source.stationarity.gyro_noise_rad_s == Approx(2e-2));
    CHECK_FALSE(from_source.stationarity.gyro_noise_remembered);
    opt.gyro_noise_density_rad_s_sqrt_hz = 3e-3;
    const CalibratorOptions from_flag = calibrator_options_for(opt, none, 100.0, &stored);
    CHECK(from_flag.stationarity.gyro_noise_rad_s == Approx(3e-2));
    CHECK_FALSE(from_flag.stationarity.gyro_noise_remembered);
    const CalibratorOptions nothing = calibrator_options_for(DaemonOptions{}, none, 100.0, nullptr);
    CHECK(nothing.stationarity.gyro_noise_rad_s == 0);
}
