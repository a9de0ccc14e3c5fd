// The state store: files that round-trip with a checksum, corrupt ones set
// aside, write errors as values, and writes that a SIGKILL never tears.
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <sys/wait.h>
#include <unistd.h>
#include <catch2/catch.hpp>
#include <cmath>

#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <set>

#include "daemon/state_store.h"
#include "model/base/crc32.h"
#include "model/base/rng.h"
#include "support/test_support.h"

using namespace gyrod;

namespace {
DeviceState example() {
    DeviceState s;
    s.device_id = "sim-sim0-s1";
    s.bias_rad_s = Vec3(0.01, -0.02, 0.03);
    s.sigma_rad_s = Vec3::Constant(1e-4);
    s.unix_s = 1.7e9;
    s.method = "mean";
    s.still_s = 12.5;
    s.history.push_back({Vec3(0.011, -0.019, 0.031), Vec3::Constant(2e-4), 31.5, true, 1.6e9, 3});
    s.gyro_noise_density_rad_s_sqrt_hz = 1e-3;
    return s;
}
}  // namespace

TEST_CASE("state files round-trip and carry a checksum", "[state]") {
    test::TempDir dir;
    StateStore store(dir.path());
    REQUIRE(store.save(example()).ok());
    CHECK(store.writes() == 1);
    auto r = store.load("sim-sim0-s1");
    REQUIRE(r.state);
    CHECK_FALSE(r.corrupt);
    CHECK(r.state->bias_rad_s.y() == Approx(-0.02));
    REQUIRE(r.state->history.size() == 1);
    CHECK(r.state->history[0].has_temp);
    CHECK(r.state->history[0].temp_c == Approx(31.5));
    CHECK_FALSE(r.state->history[0].has_transient);  // none measured: none written, none read
    CHECK_FALSE(std::filesystem::exists(store.path_for("sim-sim0-s1") + ".tmp"));
    auto none = store.load("other");
    CHECK_FALSE(none.state);
    CHECK_FALSE(none.corrupt);
}

TEST_CASE("a boot's power-on transient round-trips in the history, and a bad one is refused", "[state]") {
    test::TempDir dir;
    StateStore store(dir.path());
    DeviceState s = example();
    s.history[0].has_transient = true;
    s.history[0].transient_rad_s = Vec3(4e-4, -5e-4, 6e-4);
    s.history[0].transient_sigma_rad_s = Vec3::Constant(3e-4);
    REQUIRE(store.save(s).ok());
    auto r = store.load("sim-sim0-s1");
    REQUIRE(r.state);
    REQUIRE(r.state->history[0].has_transient);
    CHECK(r.state->history[0].transient_rad_s.y() == Approx(-5e-4));
    CHECK(r.state->history[0].transient_sigma_rad_s.z() == Approx(3e-4));
    // One field without the other, or a negative sigma, is no transient.
    for (const char* bad : {R"("transient_rad_s":[1e-4,1e-4,1e-4])",
                            R"("transient_rad_s":[1e-4,1e-4,1e-4],"transient_sigma_rad_s":[-1,1e-4,1e-4])"}) {
        auto j = nlohmann::json::parse(serialize_state(example()));
        j.erase("crc32");
        auto entry = nlohmann::json::parse(std::string("{") + bad + "}");
        for (auto& [k, v] : entry.items()) j["history"][0][k] = v;
        INFO(bad);
        CHECK_FALSE(parse_state_import(j.dump(), 1.0).ok());
    }
}

TEST_CASE("a boot's early-offset Bayes factor round-trips in the history, and a bad one is refused", "[state]") {
    test::TempDir dir;
    StateStore store(dir.path());
    DeviceState s = example();
    s.history.push_back(s.history[0]);
    s.history[0].has_early_offset = true;
    s.history[0].early_offset_log_bf = -3.25;
    REQUIRE(store.save(s).ok());
    auto r = store.load("sim-sim0-s1");
    REQUIRE(r.state);
    REQUIRE(r.state->history[0].has_early_offset);
    CHECK(r.state->history[0].early_offset_log_bf == -3.25);
    CHECK_FALSE(r.state->history[1].has_early_offset);  // none measured: none written, none read
    for (const char* bad : {R"("x")", "1e9", "-51", "null", "[1]"}) {
        auto j = nlohmann::json::parse(serialize_state(example()));
        j.erase("crc32");
        j["history"][0]["early_offset_log_bf"] = nlohmann::json::parse(bad);
        INFO(bad);
        auto imported = parse_state_import(j.dump(), 1.0);
        REQUIRE_FALSE(imported.ok());
        CHECK(imported.error().message.find("early_offset_log_bf") != std::string::npos);
    }
}

TEST_CASE("a boot's settling profile round-trips in the history, and a bad one is refused", "[state]") {
    test::TempDir dir;
    StateStore store(dir.path());
    DeviceState s = example();
    s.history.push_back(s.history[0]);
    SettlingProfile& p = s.history[0].settling;
    p.bin_s = 0.25;
    p.bins = 6;
    for (int k = 0; k < p.bins; ++k) {
        p.offset_rad_s[size_t(k)] = Vec3(1e-3 * k, -2e-4, 3.5e-5);
        p.var_rad2_s2[size_t(k)] = k == 0 ? 0.0 : 4e-6 + 1e-7 * k;  // bin 0 had no data
    }
    REQUIRE(store.save(s).ok());
    auto r = store.load("sim-sim0-s1");
    REQUIRE(r.state);
    const SettlingProfile& q = r.state->history[0].settling;
    REQUIRE(q.measured());
    CHECK(q.bin_s == 0.25);
    REQUIRE(q.bins == 6);
    for (int k = 0; k < q.bins; ++k) {
        CHECK(q.offset_rad_s[size_t(k)] == p.offset_rad_s[size_t(k)]);
        CHECK(q.var_rad2_s2[size_t(k)] == p.var_rad2_s2[size_t(k)]);
    }
    CHECK_FALSE(r.state->history[1].settling.measured());  // none measured: none written, none read
    for (const char* bad : {R"("x")", R"({"bin_s":0.25,"offset_rad_s":[[0,0,0]]})",
                            R"({"bin_s":0,"offset_rad_s":[[0,0,0]],"var_rad2_s2":[1e-6]})",
                            R"({"bin_s":0.25,"offset_rad_s":[],"var_rad2_s2":[]})",
                            R"({"bin_s":0.25,"offset_rad_s":[[0,0,0]],"var_rad2_s2":[1e-6,1e-6]})",
                            R"({"bin_s":0.25,"offset_rad_s":[[0,0]],"var_rad2_s2":[1e-6]})",
                            R"({"bin_s":0.25,"offset_rad_s":[[0,"x",0]],"var_rad2_s2":[1e-6]})",
                            R"({"bin_s":0.25,"offset_rad_s":[[0,0,0]],"var_rad2_s2":[-1e-6]})",
                            R"({"bin_s":0.25,"offset_rad_s":[[0,0,0]],"var_rad2_s2":[null]})",
                            R"({"bin_s":0.25,"offset_rad_s":[[0,1e200,0]],"var_rad2_s2":[1e-6]})",
                            R"({"bin_s":0.25,"offset_rad_s":[[0,0,0]],"var_rad2_s2":[1e200]})"}) {
        auto j = nlohmann::json::parse(serialize_state(example()));
        j.erase("crc32");
        j["history"][0]["settling"] = nlohmann::json::parse(bad);
        INFO(bad);
        auto imported = parse_state_import(j.dump(), 1.0);
        REQUIRE_FALSE(imported.ok());
        CHECK(imported.error().message.find("settling") != std::string::npos);
    }
    // More bins than a profile holds.
    auto j = nlohmann::json::parse(serialize_state(example()));
    j.erase("crc32");
    nlohmann::json offsets = nlohmann::json::array(), vars = nlohmann::json::array();
    for (int k = 0; k <= kMaxSettlingBins; ++k) {
        offsets.push_back({0.0, 0.0, 0.0});
        vars.push_back(1e-6);
    }
    j["history"][0]["settling"] = {{"bin_s", 0.25}, {"offset_rad_s", offsets}, {"var_rad2_s2", vars}};
    CHECK_FALSE(parse_state_import(j.dump(), 1.0).ok());
    j["history"][0]["settling"]["offset_rad_s"].erase(0);
    j["history"][0]["settling"]["var_rad2_s2"].erase(0);
    CHECK(parse_state_import(j.dump(), 1.0).ok());  // as many as it holds
}

TEST_CASE("a state of the boots remembered, each with all it measured, fits one import request", "[state]") {
    // Every field a boot can carry, at full precision, for history_boots boots.
    DeviceState s = example();
    BootRecord b = s.history[0];
    b.has_temp = b.has_transient = b.has_early_offset = true;
    b.temp_c = -12.3456789012345;
    b.transient_rad_s = Vec3::Constant(-1.23456789012345e-3);
    b.transient_sigma_rad_s = Vec3::Constant(1.23456789012345e-3);
    b.early_offset_log_bf = -12.3456789012345;
    b.unix_s = 1797318493.123456;
    b.settling.bin_s = 0.25;
    b.settling.bins = 6;
    b.settling.offset_rad_s.fill(Vec3::Constant(-1.23456789012345e-3));
    b.settling.var_rad2_s2.fill(4.123456789012345e-6);
    s.history.assign(size_t(StateOptions{}.history_boots), b);
    const std::string text = serialize_state(s);
    INFO(text.size() << " bytes");
    // The import request wraps it in a line of its own: room to spare.
    CHECK(text.size() + 256 < ServerOptions{}.max_request_bytes);
    CHECK(parse_state_import(text, 1.0).ok());
}

TEST_CASE("corrupt, truncated or tampered state is moved aside", "[state]") {
    test::TempDir dir;
    StateStore store(dir.path());
    const std::string text = serialize_state(example());
    const std::string path = store.path_for("sim-sim0-s1");
    const std::vector<std::string> bad = {
        text.substr(0, text.size() / 2),  // truncated
        "\x01\x02garbage\xff",            // garbage
        [&] {
            std::string t = text;
            t[t.find("0.01")] = '9';
            return t;
        }(),  // bit flip, checksum mismatch
        "",   // empty
    };
    for (const auto& content : bad) {
        std::ofstream(path, std::ios::binary) << content;
        auto r = store.load("sim-sim0-s1");
        CHECK_FALSE(r.state);
        CHECK(r.corrupt);
        CHECK(std::filesystem::exists(path + ".corrupt"));
        CHECK_FALSE(std::filesystem::exists(path));
        std::filesystem::remove(path + ".corrupt");
    }
}

TEST_CASE("an unwritable state directory is an error value", "[state]") {
    StateStore store("/nonexistent/dir");
    auto st = store.save(example());
    REQUIRE_FALSE(st.ok());
    CHECK(st.error().message.find("/nonexistent/dir") != std::string::npos);
    CHECK(store.write_errors() == 1);
}

TEST_CASE("SIGKILL at random moments during state writes leaves the old or the new state", "[state][crash]") {
    test::TempDir dir;
    StateStore probe(dir.path());
    const std::string path = probe.path_for("sim-sim0-s1");
    Rng rng(81);
    int kills = 0;
    for (int round = 0; round < 200; ++round) {
        const pid_t pid = ::fork();
        if (pid == 0) {
            // Writes states numbered by still_s, as fast as it can, until killed.
            StateStore store(dir.path());
            DeviceState s = example();
            for (int k = 0;; ++k) {
                s.still_s = round * 100000 + k;
                (void)store.save(s);
            }
        }
        ::usleep(useconds_t(rng.uniform(200, 8000)));
        ::kill(pid, SIGKILL);
        int st = 0;
        ::waitpid(pid, &st, 0);
        kills += WIFSIGNALED(st) ? 1 : 0;
        if (!std::filesystem::exists(path)) continue;  // killed before the very first rename
        auto r = probe.load("sim-sim0-s1");
        INFO("round " << round);
        REQUIRE(r.state);  // parses and checks: never a torn file
        REQUIRE_FALSE(r.corrupt);
        CHECK(r.state->bias_rad_s.y() == Approx(-0.02));
        CHECK(std::fmod(r.state->still_s, 1.0) == 0.0);
    }
    CHECK(kills == 200);
}

TEST_CASE("state writer: a failed write is retried until the directory is back, and the newest state wins",
          "[state][threads]") {
    test::TempDir dir;
    const std::string state_dir = dir / "state";
    std::ofstream(state_dir) << "a file where the directory should be\n";
    StateStore store(state_dir);
    StateWriter writer(store, 0.05);
    DeviceState s = example();
    writer.submit(s);
    // Waits bounded at 20 s: the writer retries every 50 ms, but a loaded
    // machine under qemu-user may take its time.
    for (int i = 0; i < 4000 && writer.failing() == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    CHECK(writer.failing() == 1);
    CHECK(store.write_errors() >= 1);
    s.still_s = 99;
    writer.submit(s);  // supersedes the failed one
    std::filesystem::remove(state_dir);
    for (int i = 0; i < 4000 && writer.failing() > 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    writer.flush();
    CHECK(writer.failing() == 0);
    auto r = store.load(s.device_id);
    REQUIRE(r.state);
    CHECK(r.state->still_s == 99);
}

TEST_CASE("state writer: a flush while a failing write is under way tries that state once more", "[state][threads]") {
    // What blocks the write goes away while a write is failing on it: flush()
    // must not return with that state still off the disk (shutdown would
    // lose it). A directory where the state file goes fails the rename, after
    // the temp file's fsync: a window of a millisecond or so.
    test::TempDir dir;
    StateStore store(dir.path());
    StateWriter writer(store, 3600.0);  // no timed retry: only flush() may try again
    DeviceState s = example();
    const std::string path = store.path_for(s.device_id);
    Rng rng(27);
    int lost = 0;
    for (int round = 0; round < 1000; ++round) {
        std::filesystem::remove_all(path);
        std::filesystem::create_directories(path + "/in-the-way");
        s.still_s = round;
        writer.submit(s);
        std::this_thread::sleep_for(std::chrono::microseconds(int(rng.uniform(0, 300))));
        std::filesystem::remove_all(path);
        writer.flush();
        auto r = store.load(s.device_id);
        lost += (writer.failing() != 0 || !r.state || r.state->still_s != round) ? 1 : 0;
    }
    CHECK(lost == 0);
}

TEST_CASE("a state file under a device's old id moves to its new id, the old one kept aside", "[state]") {
    test::TempDir dir;
    StateStore store(dir.path());
    DeviceState s = example();
    s.device_id = "phone-serial/dev/ttyACM0";
    REQUIRE(store.save(s).ok());
    auto m = store.migrate("phone-serial/dev/ttyACM0", "phone-serial-usb-Google_Pixel_7_1A2B3C-if00");
    REQUIRE(m.state);
    CHECK(m.state->device_id == "phone-serial-usb-Google_Pixel_7_1A2B3C-if00");
    CHECK(m.message.find("migrated the state of phone-serial/dev/ttyACM0") != std::string::npos);
    auto again = store.load("phone-serial-usb-Google_Pixel_7_1A2B3C-if00");
    REQUIRE(again.state);
    CHECK(again.state->bias_rad_s.y() == Approx(-0.02));
    CHECK(again.state->history.size() == 1);
    CHECK_FALSE(std::filesystem::exists(store.path_for("phone-serial/dev/ttyACM0")));
    CHECK(std::filesystem::exists(store.path_for("phone-serial/dev/ttyACM0") + ".migrated"));
    CHECK_FALSE(store.migrate("phone-serial/dev/ttyACM0", "x").state);  // nothing left to move
}

TEST_CASE("a state dir writable by group or others is neither read nor written, and says why", "[state]") {
    test::TempDir dir;
    const std::string state_dir = dir / "state";
    REQUIRE(::mkdir(state_dir.c_str(), 0700) == 0);
    StateStore good(state_dir);
    CHECK(good.check_dir().ok());
    DeviceState s;
    s.device_id = "d";
    REQUIRE(good.save(s).ok());
    REQUIRE(::chmod(state_dir.c_str(), 0777) == 0);
    StateStore open_dir(state_dir);
    const auto st = open_dir.check_dir();
    REQUIRE_FALSE(st.ok());
    CHECK(st.error().message == "state dir " + state_dir + " is writable by others (mode 0777); chmod 0700 it");
    CHECK_FALSE(open_dir.load("d").state);
    CHECK_FALSE(open_dir.save(s).ok());
    CHECK(open_dir.write_errors() == 1);
    REQUIRE(::chmod(state_dir.c_str(), 0770) == 0);
    StateStore group_dir(state_dir);
    CHECK(group_dir.check_dir().error().message.find("writable by its group") != std::string::npos);
}

TEST_CASE("a state file with a valid checksum but fields of the wrong type is read without throwing", "[state]") {
    DeviceState s;
    s.device_id = "d";
    nlohmann::json j = nlohmann::json::parse(serialize_state(s));
    j.erase("crc32");
    j["unix_s"] = "yesterday";
    j["still_s"] = nlohmann::json::array();
    j["method"] = 7;
    j["noise"] = {{"gyro_noise_density_rad_s_sqrt_hz", "high"}};
    char sum[16];
    std::snprintf(sum, sizeof sum, "%08x", crc32(j.dump()));
    j["crc32"] = sum;
    Result<DeviceState> r = make_error(EINVAL, "not run");
    REQUIRE_NOTHROW(r = parse_state(j.dump()));
    REQUIRE(r.ok());
    CHECK(r->unix_s == 0);
    CHECK(r->method.empty());
}

TEST_CASE("an imported state is the export's form or a bare bias, checked, and implausible ones are refused",
          "[state]") {
    const std::string exported = state_object_json(example());
    auto back = parse_state_import(exported, 0.2);
    REQUIRE(back);
    CHECK(back->device_id == "sim-sim0-s1");
    CHECK(back->history.size() == 1);
    CHECK(back->bias_rad_s.z() == Approx(0.03));

    // A changed value with the old checksum is a transfer that went wrong.
    std::string tampered = exported;
    const auto at = tampered.find("0.03");
    REQUIRE(at != std::string::npos);
    tampered.replace(at, 4, "0.04");
    auto bad = parse_state_import(tampered, 0.2);
    REQUIRE_FALSE(bad);
    CHECK(bad.error().message.find("checksum mismatch") != std::string::npos);

    // Factory provisioning: no checksum, device, schema or history.
    auto bare = parse_state_import(R"({"bias_rad_s":[0.01,0.02,0.03],"sigma_rad_s":[1e-3,1e-3,1e-3]})", 0.2);
    REQUIRE(bare);
    CHECK(bare->device_id.empty());
    CHECK(bare->history.empty());

    for (const char* wrong : {R"({"bias_rad_s":[0.5,0,0],"sigma_rad_s":[1e-3,1e-3,1e-3]})",  // beyond the limit
                              R"({"bias_rad_s":[0,0,0],"sigma_rad_s":[0,1e-3,1e-3]})",       // no uncertainty
                              R"({"bias_rad_s":[0,0],"sigma_rad_s":[1e-3,1e-3,1e-3]})",      // two axes
                              R"({"schema":2,"bias_rad_s":[0,0,0],"sigma_rad_s":[1,1,1]})", R"([1])", "{",
                              R"({"bias_rad_s":[0,0,0],"sigma_rad_s":[1e-3,1e-3,1e-3],"device":7})"}) {
        INFO(wrong);
        CHECK_FALSE(parse_state_import(wrong, 0.2));
    }
    auto history = parse_state_import(
        R"({"bias_rad_s":[0,0,0],"sigma_rad_s":[1e-3,1e-3,1e-3],"history":[{"bias_rad_s":[9,0,0],"sigma_rad_s":[1,1,1]}]})",
        0.2);
    REQUIRE_FALSE(history);
    CHECK(history.error().message == "implausible history entry");
}

TEST_CASE("forget moves the state aside, and a pending write of it is dropped", "[state][threads]") {
    test::TempDir dir;
    StateStore store(dir.path());
    REQUIRE(store.save(example()).ok());
    auto aside = store.forget("sim-sim0-s1");
    REQUIRE(aside);
    CHECK(*aside == store.path_for("sim-sim0-s1") + ".forgotten");
    CHECK(std::filesystem::exists(*aside));
    CHECK_FALSE(store.load("sim-sim0-s1").state);
    auto again = store.forget("sim-sim0-s1");  // nothing stored: not an error
    REQUIRE(again);
    CHECK(again->empty());

    StateWriter writer(store, 0.1);
    writer.drop("sim-sim0-s1");
    writer.submit(example());
    writer.drop("sim-sim0-s1");  // a write under way finishes; a pending one is gone
    REQUIRE(store.forget("sim-sim0-s1"));
    writer.flush();
    CHECK_FALSE(store.load("sim-sim0-s1").state);  // nothing was written after the forget
}

TEST_CASE("state file names are one per device id, whatever its bytes, and fit the filesystem", "[state]") {
    CHECK(state_file_name("sim-sim0-s1") == "sim-sim0-s1.state");  // the usual ids keep their names
    const std::vector<std::string> ids = {"a/b",
                                          "a_b",
                                          "a%2Fb",
                                          "a:b",
                                          ".",
                                          "..",
                                          ".hidden",
                                          "a\nb",
                                          std::string(300, 'x'),
                                          std::string(300, 'x') + "y",
                                          "\xe9t\xe9"};
    std::set<std::string> names;
    for (const auto& id : ids) {
        const std::string n = state_file_name(id);
        INFO(id << " -> " << n);
        CHECK(n.size() <= 200);
        CHECK(n.find('/') == std::string::npos);
        CHECK(n.front() != '.');
        names.insert(n);
    }
    CHECK(names.size() == ids.size());
}

TEST_CASE("a state file under the old name rule is adopted only when it names this device", "[state]") {
    test::TempDir dir;
    StateStore store(dir.path());
    DeviceState a = example();
    a.device_id = "a_b";  // the old rule gave "a/b" this file too
    REQUIRE(store.save(a).ok());
    LoadResult other = store.load("a/b");
    CHECK_FALSE(other.state);
    CHECK_FALSE(other.corrupt);  // another device's file: left alone, not moved aside
    CHECK(store.load("a_b").state);
    // A file of "a:b" under its old name "a_b.state"'s rule moves to its own name.
    DeviceState c = example();
    c.device_id = "a:c";
    {
        std::ofstream out(dir / "a_c.state");
        out << serialize_state(c);
    }
    LoadResult lc = store.load("a:c");
    REQUIRE(lc.state);
    CHECK(lc.state->device_id == "a:c");
    CHECK(std::filesystem::exists(store.path_for("a:c")));
    CHECK_FALSE(std::filesystem::exists(dir / "a_c.state"));
}

TEST_CASE("a state dir is locked for one gyrod, and a second lock names the first one's pid", "[state]") {
    test::TempDir dir;
    auto first = lock_state_dir(dir.path());
    REQUIRE(first.ok());
    const pid_t child = ::fork();
    if (child == 0) {  // flock locks are per open file: another process sees the lock
        auto second = lock_state_dir(dir.path());
        const bool names_pid = !second.ok() && second.error().code == EBUSY &&
                               second.error().message.find("pid " + std::to_string(::getppid())) != std::string::npos;
        std::_Exit(names_pid ? 0 : 1);
    }
    int status = 0;
    ::waitpid(child, &status, 0);
    CHECK((WIFEXITED(status) && WEXITSTATUS(status) == 0));
}

TEST_CASE("an import with a key given twice inside its state is refused", "[state]") {
    auto s = parse_state_import(R"({"bias_rad_s":[0,0,0],"sigma_rad_s":[1e-3,1e-3,1e-3],"bias_rad_s":[0.1,0,0]})", 0.2);
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().message.find("\"bias_rad_s\" is given twice") != std::string::npos);
    auto nested = parse_state_import(
        R"({"bias_rad_s":[0,0,0],"sigma_rad_s":[1e-3,1e-3,1e-3],"history":[{"bias_rad_s":[0,0,0],"sigma_rad_s":[1,1,1],"unix_s":1,"unix_s":2}]})",
        0.2);
    REQUIRE_FALSE(nested.ok());
    CHECK(nested.error().message.find("nested") != std::string::npos);
}

TEST_CASE("the still data's Allan sums round-trip in the noise, and bad ones are refused", "[state]") {
    test::TempDir dir;
    StateStore store(dir.path());
    DeviceState s = example();
    for (int k = 0; k < kAllanLevels; ++k) {
        s.allan.sum_rad2_s2[size_t(k)] = 1e-9 * (k + 1);
        s.allan.axis_sum_rad2_s2[size_t(k)] = Vec3(0.5, 1.0, 1.5) * 1e-9 * (k + 1);
        s.allan.terms[size_t(k)] = 600.0 / (k + 1);
    }
    REQUIRE(store.save(s).ok());
    auto r = store.load("sim-sim0-s1");
    REQUIRE(r.state);
    CHECK(r.state->allan.sum_rad2_s2[3] == Approx(4e-9));
    CHECK(r.state->allan.axis_sum_rad2_s2[3].isApprox(Vec3(2e-9, 4e-9, 6e-9)));
    CHECK(r.state->allan.terms[6] == Approx(600.0 / 7));
    // Sums from before the per-axis ones were kept: each axis reads as the pooled mean.
    {
        auto j = nlohmann::json::parse(serialize_state(s));
        j.erase("crc32");
        j["noise"]["allan"].erase("axis_sum_rad2_s2");
        auto pooled = parse_state_import(j.dump(), 1.0);
        REQUIRE(pooled.ok());
        CHECK(pooled->allan.axis_sum_rad2_s2[3].isApprox(Vec3::Constant(4e-9)));
    }
    // A file without them (older gyrod) reads with none.
    REQUIRE(store.save(example()).ok());
    auto old = store.load("sim-sim0-s1");
    REQUIRE(old.state);
    CHECK(old.state->allan.empty());
    CHECK_FALSE(nlohmann::json::parse(serialize_state(example()))["noise"].contains("allan"));
    // Wrong length, a negative or non-finite sum, terms without a sum's
    // consistency, or a tau that is not 1, 2, 4 ... s: refused.
    const auto with = [&](const std::function<void(nlohmann::json&)>& edit) {
        auto j = nlohmann::json::parse(serialize_state(s));
        j.erase("crc32");
        edit(j["noise"]["allan"]);
        return parse_state_import(j.dump(), 1.0);
    };
    CHECK(with([](nlohmann::json&) {}).ok());
    CHECK_FALSE(with([](nlohmann::json& a) { a["terms"].erase(0); }).ok());
    CHECK_FALSE(with([](nlohmann::json& a) { a["sum_rad2_s2"][2] = -1e-9; }).ok());
    CHECK_FALSE(with([](nlohmann::json& a) { a["sum_rad2_s2"][2] = "x"; }).ok());
    CHECK_FALSE(with([](nlohmann::json& a) { a["terms"][4] = 0; }).ok());
    CHECK_FALSE(with([](nlohmann::json& a) { a["tau_s"][1] = 3; }).ok());
    CHECK_FALSE(with([](nlohmann::json& a) { a["axis_sum_rad2_s2"].erase(0); }).ok());
    CHECK_FALSE(with([](nlohmann::json& a) { a["axis_sum_rad2_s2"][2][1] = -1e-9; }).ok());
    CHECK_FALSE(with([](nlohmann::json& a) { a["axis_sum_rad2_s2"][2] = 1e-9; }).ok());
    CHECK_FALSE(with([](nlohmann::json& a) { a["axis_sum_rad2_s2"][2] = {1e-9, 1e-9}; }).ok());
    CHECK_FALSE(with([](nlohmann::json& a) { a = 5; }).ok());
}
