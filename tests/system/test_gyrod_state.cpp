// System tier, state: the bias restored at restart, a garbage state file set
// aside, an unwritable state directory survived; the real gyrod binary.
#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "daemon/state_store.h"
#include "model/calibrator.h"
#include "support/gyrod_fixture.h"

using namespace gyrod;

TEST_CASE("restart restores the bias, and the second boot calibrates faster thanks to the prior",
          "[system][state][threads]") {
    test::TempDir dir;
    const std::vector<std::string> opts = {"--repeatability", "2e-4"};
    double first_s = 0;
    double stored_x = 0;
    {
        auto p = test::start_gyrod(dir, "sim:seed=31,boot=0,repeat=1e-4", opts);
        auto c = test::connect_gyrod(dir);
        auto [rate, t] = test::watch_until_calibrated(c);
        CHECK(rate.state != "calibrated");
        first_s = t;
        // Refining for 2 s more: the stored bias, and so the next boot's prior,
        // better than a 1 s mean (which the next boot would otherwise wait for).
        std::this_thread::sleep_for(std::chrono::seconds(2));
        REQUIRE(p->stop() == 0);
        auto st = nlohmann::json::parse(test::read_file(dir / "state/sim-sim0-s31.state"));
        stored_x = st["bias_rad_s"][0].get<double>();
        REQUIRE(st["history"].size() == 1);
        // Still past transient_settle_s: the boot's own measure of an early
        // offset, from which the next boots learn how this device settles.
        CHECK(st["history"][0]["early_offset_log_bf"].is_number());
    }
    {
        auto p = test::start_gyrod(dir, "sim:seed=31,boot=1,repeat=1e-4", opts);
        auto c = test::connect_gyrod(dir);
        auto [rate, t] = test::watch_until_calibrated(c);
        // Served at once from the stored state.
        CHECK(rate.state == "prior");
        CHECK(rate.bias[0] == Approx(stored_x).margin(1e-12));
        INFO("first boot " << first_s << " s, second boot " << t << " s to calibrated");
        CHECK(t < first_s);
        REQUIRE(p->stop() == 0);
        auto st = nlohmann::json::parse(test::read_file(dir / "state/sim-sim0-s31.state"));
        CHECK(st["history"].size() == 2);
        // A good prior finishes before a CNN-sized window: prior fused with still blocks.
        CHECK((st["method"] == "kalman" || st["method"] == "fused"));
    }
}

TEST_CASE("a garbage state file is set aside and startup proceeds", "[system][state]") {
    test::TempDir dir;
    std::filesystem::create_directories(dir / "state");
    std::ofstream(dir / "state/sim-sim0-s35.state") << "{\"schema\":1,\"trunc";
    auto p = test::start_gyrod(dir, "sim:seed=35");
    auto c = test::connect_gyrod(dir);
    test::watch_until_calibrated(c);
    CHECK(std::filesystem::exists(dir / "state/sim-sim0-s35.state.corrupt"));
    CHECK(test::read_file(dir / "log").find("moved aside") != std::string::npos);
}

TEST_CASE("an unwritable state directory gives a clear error, gyrod serves on, and the state is saved once it is back",
          "[system][state][threads]") {
    test::TempDir dir;
    auto p = test::start_gyrod(dir, "sim:seed=45", {"--state-write-interval", "0.5", "--state-retry-interval", "0.3"});
    auto c = test::connect_gyrod(dir);
    test::watch_until_calibrated(c);
    const std::string file = dir / "state/sim-sim0-s45.state";
    for (int i = 0; i < 100 && !std::filesystem::exists(file); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    REQUIRE(std::filesystem::exists(file));
    // The directory goes away and a plain file takes its place: every write fails.
    std::filesystem::remove_all(dir / "state");
    std::ofstream(dir / "state") << "not a directory\n";
    auto status = [&] {
        auto s = test::connect_gyrod(dir);
        REQUIRE(s.send(R"({"cmd":"status"})").ok());
        for (int i = 0; i < 10; ++i) {
            auto line = s.read_line(3000);
            REQUIRE(line.ok());
            if (*line && client::line_class(**line) == "STATUS") return nlohmann::json::parse(**line);
        }
        FAIL("no STATUS");
        return nlohmann::json{};
    };
    nlohmann::json j;
    for (int i = 0; i < 60; ++i) {
        j = status();
        if (j["state_write_errors"].get<uint64_t>() >= 3) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    INFO(j.dump());
    CHECK(j["state_write_errors"].get<uint64_t>() >= 3);
    CHECK(j["state_unsaved_devices"] == 1);
    // Rates still flow to the watching client.
    int rates = 0;
    for (int i = 0; i < 400 && rates < 100; ++i) {
        auto line = c.read_line(1000);
        REQUIRE(line.ok());
        if (*line && client::parse_rate(**line)) ++rates;
    }
    CHECK(rates == 100);
    const std::string log = test::read_file(dir / "log");
    CHECK(log.find("state not saved") != std::string::npos);
    CHECK(log.find("still serving, retrying") != std::string::npos);
    // The directory comes back (gyrod recreates it): the newest state lands.
    std::filesystem::remove(dir / "state");
    for (int i = 0; i < 100 && !std::filesystem::exists(file); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    REQUIRE(std::filesystem::exists(file));
    CHECK(parse_state(test::read_file(file)).ok());
    for (int i = 0; i < 50; ++i) {
        j = status();
        if (j["state_unsaved_devices"] == 0) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    CHECK(j["state_unsaved_devices"] == 0);
    // The writer thread logs the recovery just after it counts it.
    for (int i = 0; i < 100 && test::read_file(dir / "log").find("state saved again") == std::string::npos; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    CHECK(test::read_file(dir / "log").find("state saved again") != std::string::npos);
}

TEST_CASE("gyroctl state: export, forget, and an import that is served at once and kept across a restart",
          "[system][state]") {
    test::TempDir dir;
    const std::string gyroctl = std::string(GYROD_TOOLS_DIR) + "/gyroctl", id = "sim-sim0-s71";
    const auto ctl = [&](std::vector<std::string> args, const std::string& out) {
        args.insert(args.begin(), {gyroctl, "--socket", dir / "s"});
        return test::run_tool(args, out);
    };
    auto p = test::start_gyrod(dir, "sim:seed=71");
    auto c = test::connect_gyrod(dir);
    test::watch_until_calibrated(c);

    // Export: the stored calibration, as the state file holds it.
    REQUIRE(ctl({"state", "export", "--device", id, "--output", dir / "export.json"}, dir / "export.log") == 0);
    const auto exported = nlohmann::json::parse(test::read_file(dir / "export.json"));
    CHECK(exported["device"] == id);
    CHECK(exported["history"].size() == 1);
    CHECK(exported.contains("crc32"));

    // Forget: the file goes aside and the device starts from nothing.
    REQUIRE(ctl({"state", "forget", "--device", id}, dir / "forget.log") == 0);
    CHECK(std::filesystem::exists(dir / ("state/" + id + ".state.forgotten")));
    CHECK_FALSE(std::filesystem::exists(dir / ("state/" + id + ".state")));
    REQUIRE(ctl({"--json", "state", "show"}, dir / "show.log") == 0);
    CHECK(test::read_file(dir / "show.log").find("\"state\":null") != std::string::npos);

    // A refused import says why and changes nothing.
    std::ofstream(dir / "absurd.json") << R"({"bias_rad_s":[3,0,0],"sigma_rad_s":[1e-3,1e-3,1e-3]})";
    CHECK(ctl({"state", "import", "--device", id, dir / "absurd.json"}, dir / "absurd.log") == 1);
    CHECK(test::read_file(dir / "absurd.log").find("implausible bias") != std::string::npos);
    CHECK(ctl({"state", "import", dir / "absurd.json"}, dir / "noid.log") == 1);
    CHECK(ctl({"state", "import", "--device", "nope", dir / "export.json"}, dir / "nope.log") == 1);
    // The device, still, may have calibrated again since the forget and
    // written that (1.3 s after it, which a slow run can take to get here):
    // what must not be on disk is the refused bias, or a file for "nope".
    if (const auto file = dir / ("state/" + id + ".state"); std::filesystem::exists(file)) {
        const auto stored = parse_state(test::read_file(file));
        REQUIRE(stored.ok());
        CHECK(std::abs(stored->bias_rad_s[0]) < 0.5);
    }
    CHECK_FALSE(std::filesystem::exists(dir / ("state/" + state_file_name("nope"))));

    // Factory provisioning over the protocol: the next record serves the imported bias.
    const nlohmann::json provisioned = {{"bias_rad_s", {0.011, -0.022, 0.033}}, {"sigma_rad_s", {1e-3, 1e-3, 1e-3}}};
    const std::string reply = test::request_reply(
        c, nlohmann::json{{"cmd", "import"}, {"device", id}, {"state", provisioned}}.dump(), "IMPORT");
    CHECK(nlohmann::json::parse(reply)["state"]["history"].size() == 1);
    // Replies go before queued records, so up to a queue of older ones may come first.
    std::optional<client::Rate> served;
    for (int records = 0; !served && records < 1000;) {
        auto line = c.read_line(2000);
        REQUIRE((line.ok() && *line));
        if (auto r = client::parse_rate(**line); r && ++records && r->bias[0] == 0.011) served = r;
    }
    REQUIRE(served);
    CHECK(served->state == "prior");
    CHECK(served->bias[1] == -0.022);
    CHECK(served->bias[2] == 0.033);
    REQUIRE(p->stop() == 0);

    // After a restart it is still there: the first history entry is the import.
    p = test::start_gyrod(dir, "sim:seed=71");
    { auto again = test::connect_gyrod(dir); }
    REQUIRE(ctl({"state", "export", "--device", id, "-o", dir / "after.json"}, dir / "after.log") == 0);
    const auto after = nlohmann::json::parse(test::read_file(dir / "after.json"));
    REQUIRE(after["history"].size() >= 1);
    CHECK(after["history"][0]["bias_rad_s"][1].get<double>() == Approx(-0.022).margin(1e-12));
    CHECK(after["method"].is_string());

    // The export goes back in whole (checksum, history), as on a new board.
    REQUIRE(ctl({"state", "import", dir / "export.json"}, dir / "back.log") == 0);
    REQUIRE(ctl({"state", "export", "--device", id, "-o", dir / "back.json"}, dir / "back2.log") == 0);
    const auto back = nlohmann::json::parse(test::read_file(dir / "back.json"));
    REQUIRE(back["history"].size() >= 1);  // a calibration since may have added this boot's entry
    CHECK(back["history"][0] == exported["history"][0]);
}

namespace {
// SECONDS (400) of a still device at 100 Hz from gyro-sim --sim SPEC, as
// dir/rec.csv (file: tells gyrod no noise terms).
void record_still_device(const test::TempDir& dir, const std::string& seed, const std::string& spec,
                         const std::string& seconds = "400", int boot = 0) {
    REQUIRE(test::run_tool({std::string(GYROD_TOOLS_DIR) + "/gyro-sim", "--seconds", seconds, "--rate", "100", "--seed",
                            seed, "--boot", std::to_string(boot), "--sim", spec, "-o", dir / "rec.csv"},
                           dir / "sim.log") == 0);
}

// gyrod replaying dir/rec.csv to its end, one boot: its device's STATUS then.
nlohmann::json replay_to_end(const test::TempDir& dir, const std::vector<std::string>& extra = {}) {
    auto p = test::start_gyrod(dir, "file:" + dir / "rec.csv" + ",speed=0", extra);
    auto c = test::connect_gyrod(dir);
    nlohmann::json dev;
    for (int i = 0; i < 600; ++i) {
        dev = test::status_json(c)["devices"][0];
        if (dev["state"] == "ended") break;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    INFO(dev.dump());
    REQUIRE(dev["state"] == "ended");
    REQUIRE(p->stop() == 0);
    return dev;
}
}  // namespace

// A device whose bias walks, as one axis of x_stat_6 does (K 6.2e-5 there,
// ten times the other DOTs'): not told K, gyrod learns it as it learns B,
// and says so in STATUS; told K, it keeps it.
TEST_CASE("a device's rate random walk is learned from its still data and kept for its next boots", "[system][state]") {
    test::TempDir dir;
    record_still_device(dir, "8", "noise=1.3e-4,bi=6.7e-5,rrw=6e-5");
    const nlohmann::json first = replay_to_end(dir);
    const nlohmann::json second = replay_to_end(dir);
    INFO("first boot " << first.dump() << "\nsecond boot " << second.dump());
    CHECK(second["rrw_from"] == "learned");
    CHECK(second["rrw_rad_s_sqrt_s"].get<double>() == Approx(6e-5).epsilon(0.5));
    REQUIRE(second["rrw_axes_rad_s_sqrt_s"].size() == 3);
    for (const auto& k : second["rrw_axes_rad_s_sqrt_s"]) CHECK(k.get<double>() == Approx(6e-5).epsilon(0.5));
    const nlohmann::json told = replay_to_end(dir, {"--rrw", "2e-5"});
    INFO("told " << told.dump());
    CHECK(told["rrw_from"] == "told");
    CHECK(told["rrw_rad_s_sqrt_s"].get<double>() == Approx(2e-5));
    for (const auto& k : told["rrw_axes_rad_s_sqrt_s"]) CHECK(k.get<double>() == Approx(2e-5));
}

TEST_CASE("a device's bias instability is learned from its still data and kept for its next boots", "[system][state]") {
    // A device like the Xsens DOT: N 1.3e-4 rad/s/sqrt(Hz), B 6.7e-5 rad/s.
    test::TempDir dir;
    record_still_device(dir, "7", "noise=1.3e-4,bi=6.7e-5,rrw=0");
    const auto replay_status = [&] { return replay_to_end(dir); };
    const auto state_file = [&] {
        for (const auto& e : std::filesystem::directory_iterator(dir / "state"))
            if (e.path().extension() == ".state") return nlohmann::json::parse(test::read_file(e.path()));
        FAIL("no state file");
        return nlohmann::json{};
    };
    const nlohmann::json first = replay_status();
    const nlohmann::json st = state_file();
    INFO(st.dump());
    REQUIRE(st["noise"].contains("allan"));
    CHECK(st["noise"]["allan"]["terms"][0].get<double>() > 300);
    const nlohmann::json second = replay_status();
    INFO("first boot " << first.dump() << "\nsecond boot " << second.dump());
    // The second boot starts from the first one's sums, and its own add to them.
    CHECK(second["bias_instability_from"] == "learned");
    CHECK(second["bias_instability_rad_s"].get<double>() == Approx(6.7e-5).epsilon(0.4));
    CHECK(state_file()["noise"]["allan"]["terms"][0].get<double>() > st["noise"]["allan"]["terms"][0].get<double>());
    // Told B, nothing is learned over it.
    {
        auto p = test::start_gyrod(dir, "file:" + dir / "rec.csv" + ",speed=0", {"--bias-instability", "5e-5"});
        auto c = test::connect_gyrod(dir);
        nlohmann::json dev;
        for (int i = 0; i < 400; ++i) {  // null until the first sample (a slow board takes a while)
            dev = test::status_json(c)["devices"][0];
            if (!dev["bias_instability_from"].is_null()) break;
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
        }
        INFO(dev.dump());
        REQUIRE(dev["bias_instability_from"] == "told");
        CHECK(dev["bias_instability_rad_s"].get<double>() == Approx(5e-5));
        REQUIRE(p->stop() == 0);
    }
}

// What a device's boots taught of its settling is in STATUS: a device whose
// boots hold a step after power-up reads a higher early-offset probability
// boot after boot, and one that settles at once a lower one.
TEST_CASE("STATUS says what a device's boots taught of its settling", "[system][state]") {
    const CalibratorOptions defaults;
    const auto settling_after = [](const test::TempDir& dir, const std::string& spec, int boots) {
        // Each boot its own power-up: the same device, its own noise.
        std::vector<nlohmann::json> seen;
        for (int b = 0; b < boots; ++b) {
            record_still_device(dir, "12", spec, "20", b);
            seen.push_back(replay_to_end(dir)["settling"]);
        }
        return seen;
    };
    // A 10 sigma step (sigma of a 1 s mean 1e-4 rad/s) from 0.3 s for 0.8 s.
    test::TempDir held;
    const auto steps = settling_after(
        held, "noise=1e-4,transient=1e-3,transient_shape=step,transient_onset=0.3,transient_duration=0.8", 3);
    test::TempDir clean;
    const auto settles = settling_after(clean, "noise=1e-4", 3);
    double first_boot_possible = 0;  // either device's first boot: nothing to weigh
    for (const auto* seen : {&steps, &settles}) {
        INFO("boots " << (*seen)[0].dump() << " " << (*seen)[1].dump() << " " << (*seen)[2].dump());
        const nlohmann::json& first = (*seen)[0];
        REQUIRE(first.is_object());
        CHECK(first["settle_s"] == Approx(defaults.transient_settle_s));
        CHECK(first["boots"] == 0);
        CHECK(first["early_offset_probability"] == Approx(defaults.early_offset_probability));
        CHECK(first["offset_in_progress_probability"] == 0);  // nothing to weigh it against on a first boot
        REQUIRE(first["transient_sigma_rad_s"].size() == 3);
        for (const auto& v : first["transient_sigma_rad_s"]) CHECK(v.get<double>() > 0);
        CHECK((*seen)[2]["boots"] == 2);
        CHECK(first["shape"] == "exponential");
        CHECK(first["profiles"] == 0);
        CHECK(first["shape_sigmas"].is_null());  // nothing to weigh
        first_boot_possible += first["shape_possible"].get<double>();
        CHECK((*seen)[2]["profiles"] == 2);
    }
    // The held step is a shape of its own, which its boots' profiles (kept
    // in the state's history) taught; the clean device settles as modelled.
    CHECK(steps[2]["shape"] == "learned");
    CHECK(settles[2]["shape"] == "exponential");
    // How far each stood beyond the exponential, beside the threshold.
    REQUIRE(steps[2]["shape_sigmas"].is_number());
    REQUIRE(settles[2]["shape_sigmas"].is_number());
    CHECK(steps[2]["shape_sigmas"].get<double>() > defaults.settling_shape_sigmas);
    CHECK(settles[2]["shape_sigmas"].get<double>() < defaults.settling_shape_sigmas);
    // A learned shape is not also possible; below the threshold, the share
    // is how far the deviate is between the two (0 below the lower one).
    CHECK(steps[2]["shape_possible"] == 0);
    const double z = settles[2]["shape_sigmas"].get<double>(), lo = defaults.settling_shape_possible_sigmas;
    CHECK(settles[2]["shape_possible"].get<double>() ==
          Approx(std::clamp((z - lo) / (defaults.settling_shape_sigmas - lo), 0.0, 1.0)));
    CHECK(first_boot_possible == 0);
    for (const auto& entry : std::filesystem::directory_iterator(held / "state")) {
        if (entry.path().extension() != ".state") continue;
        const auto st = nlohmann::json::parse(test::read_file(entry.path()));
        REQUIRE(st["history"].size() == 3);
        for (const auto& boot : st["history"]) {
            INFO(boot.dump());
            REQUIRE(boot["settling"].is_object());
            CHECK(boot["settling"]["bin_s"] == Approx(defaults.block_s));
            CHECK(boot["settling"]["offset_rad_s"].size() == 6);
            // Bin 3 (0.75 to 1 s) is in the step: 1e-3 on every axis.
            for (const auto& x : boot["settling"]["offset_rad_s"][3]) CHECK(std::abs(x.get<double>()) > 5e-4);
        }
    }
    for (int b = 0; b < 3; ++b)
        std::printf(
            "boot %d: early offset / in progress probability, shape (deviate): held step %.3f / %.3f, %s (%s), "
            "clean %.3f / %.3f, %s (%s)\n",
            b + 1, steps[b]["early_offset_probability"].get<double>(),
            steps[b]["offset_in_progress_probability"].get<double>(), steps[b]["shape"].get<std::string>().c_str(),
            steps[b]["shape_sigmas"].dump().c_str(), settles[b]["early_offset_probability"].get<double>(),
            settles[b]["offset_in_progress_probability"].get<double>(), settles[b]["shape"].get<std::string>().c_str(),
            settles[b]["shape_sigmas"].dump().c_str());
    INFO("held " << steps[2].dump() << "\nclean " << settles[2].dump());
    CHECK(steps[2]["early_offset_probability"].get<double>() > 2 * defaults.early_offset_probability);
    CHECK(steps[2]["offset_in_progress_probability"].get<double>() > 2 * defaults.offset_in_progress_probability);
    CHECK(settles[2]["early_offset_probability"].get<double>() < defaults.early_offset_probability);
    CHECK(settles[2]["offset_in_progress_probability"].get<double>() < defaults.offset_in_progress_probability);
}

TEST_CASE("the flag --spread-flat-below-noise reaches the prior of a device whose boots agree within their noise",
          "[system][state][prior]") {
    // Nine boots of one device whose biases scatter far less than each
    // boot's own 0.3 mrad/s: the default prior narrows to about the
    // center's error, the flat one stays wider (model/prior.h). Served from
    // the state at the first sample, the settling transient not modelled so
    // that the sigma is the prior's.
    DeviceState stored;
    stored.device_id = "sim-sim0-s61";
    const double offsets[] = {0.5, -0.3, 0.1, -0.6, 0.4, 0.0, -0.2, 0.3, -0.4};  // (1e-4 rad/s)
    for (double offset : offsets) {
        BootRecord r;
        r.bias_rad_s = Vec3::Constant(0.01 + offset * 1e-4);
        r.sigma_rad_s = Vec3::Constant(3e-4);
        r.still_s = 10;
        stored.history.push_back(r);
    }
    stored.bias_rad_s = stored.history.back().bias_rad_s;
    stored.sigma_rad_s = stored.history.back().sigma_rad_s;
    stored.method = "kalman";
    stored.still_s = 10;
    const auto first_sigma = [&](bool flat) {
        test::TempDir dir;
        std::filesystem::create_directories(dir / "state");
        std::ofstream(dir / ("state/" + state_file_name(stored.device_id))) << serialize_state(stored);
        std::vector<std::string> opts = {"--transient-sigmas", "0"};
        if (flat) opts.push_back("--spread-flat-below-noise");
        auto p = test::start_gyrod(dir, "sim:seed=61,boot=9", opts);
        auto c = test::connect_gyrod(dir);
        const client::Rate first = test::watch_until_calibrated(c).first;
        CHECK(first.state == "prior");
        CHECK(first.bias[0] == Approx(0.01).margin(1e-5));  // the boots' median
        return first.bias_sigma[0];
    };
    const double log_normal = first_sigma(false), flat = first_sigma(true);
    INFO("the prior's sigma served: " << log_normal << " rad/s by default, " << flat << " flat below the noise");
    // The library's 68 % half-widths are 0.131 and 0.163 mrad/s; served with
    // the tail's share and the flicker floor, 0.176 and 0.208.
    CHECK(log_normal > 1.0e-4);
    CHECK(log_normal < 2.2e-4);
    CHECK(flat > 1.1 * log_normal);
}
