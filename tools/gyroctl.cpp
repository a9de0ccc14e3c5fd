// gyroctl: talk to gyrod. watch | record | status | devices | recalibrate |
// reload | wait | state show|export|import|forget; --json prints the
// protocol's lines. Built on libgyrod-client.
//
// Exit codes: 0 done; 1 gyrod refused the request, or wait timed out;
// 2 gyrod could not be reached (or the device is unknown to wait).
#include <signal.h>

#include <gyrod/client.h>
#include <gyrod/version.h>
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iostream>
#include <iterator>
#include <nlohmann/json.hpp>

namespace {
namespace gc = gyrod::client;
volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

struct Options {
    std::string socket_path = gc::kDefaultSocket;
    bool json_out = false;
    std::string device;
    gc::WatchOptions watch;
    double seconds = 0;
    long long count = 0;
    std::string state = "calibrated";
    double timeout_s = 60;
    std::string file;  // state export/import: "-" is stdout/stdin
};

int fail(const gc::Error& e, int code) {
    std::fprintf(stderr, "gyroctl: %s\n", e.message.c_str());
    return code;
}

void print_rate(const gc::Rate& r, int64_t t0_ns) {
    std::printf(
        "%-14s %-13s t=%9.3f s  gyro [%+9.5f %+9.5f %+9.5f] rad/s  bias [%+8.3f %+8.3f %+8.3f] "
        "+/- [%.3f %.3f %.3f] mrad/s%s\n",
        r.device.c_str(), r.state.c_str(), double(r.t_ns - t0_ns) * 1e-9, r.gyro[0], r.gyro[1], r.gyro[2],
        r.bias[0] * 1e3, r.bias[1] * 1e3, r.bias[2] * 1e3, r.bias_sigma[0] * 1e3, r.bias_sigma[1] * 1e3,
        r.bias_sigma[2] * 1e3, r.drops ? (" drops=" + std::to_string(r.drops)).c_str() : "");
    std::fflush(stdout);
}

void print_status(const gc::DaemonStatus& s) {
    std::printf("uptime %.1f s, %llu clients, %llu drops, %llu state writes, %llu write errors%s\n", s.uptime_s,
                (unsigned long long)s.clients, (unsigned long long)s.drops, (unsigned long long)s.state_writes,
                (unsigned long long)s.state_write_errors,
                s.state_unsaved_devices > 0 ? " (newest state NOT saved, retrying)" : "");
    for (const auto& d : s.devices) {
        std::printf(
            "%s  %s  (%s)\n  state %s, method %s, still %.2f/%.2f s\n"
            "  bias [%+.4f %+.4f %+.4f] +/- [%.4f %.4f %.4f] mrad/s\n"
            "  rate %.1f Hz (measured %.1f), samples %llu, gaps %llu, non-finite %llu\n",
            d.id.c_str(), d.source.c_str(), d.method.c_str(), d.state.c_str(), d.method.c_str(), d.still_s,
            d.calib_window_s, d.bias[0] * 1e3, d.bias[1] * 1e3, d.bias[2] * 1e3, d.bias_sigma[0] * 1e3,
            d.bias_sigma[1] * 1e3, d.bias_sigma[2] * 1e3, d.rate_hz, d.rate_measured_hz, (unsigned long long)d.samples,
            (unsigned long long)d.gaps, (unsigned long long)d.nonfinite);
        if (d.state == "no-data" && !d.last_error.empty()) std::printf("  no data: %s\n", d.last_error.c_str());
    }
}

// One request and its reply line: status, devices, recalibrate, reload.
int run_request(gc::Client& c, const std::string& cmd, const Options& o) {
    nlohmann::json req{{"cmd", cmd}};
    if (!o.device.empty()) req["device"] = o.device;
    const char* reply = cmd == "status"    ? "STATUS"
                        : cmd == "devices" ? "DEVICES"
                        : cmd == "reload"  ? "RELOAD"
                                           : "RECALIBRATE";
    auto line = c.request(req.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), reply,
                          cmd == "reload" ? 15000 : 5000);
    if (!line.ok()) {
        if (o.json_out && line.error().code == gc::Errc::refused)
            std::puts(nlohmann::json{{"class", "ERROR"}, {"message", line.error().message}}
                          .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)
                          .c_str());
        return fail(line.error(), line.error().code == gc::Errc::refused ? 1 : 2);
    }
    if (cmd == "status" && !o.json_out) {
        auto s = c.status(o.device);
        if (!s.ok()) return fail(s.error(), 2);
        print_status(*s);
    } else {
        std::puts(line->c_str());
    }
    return 0;
}

int run_watch(gc::Client& c, const Options& o) {
    gc::WatchOptions w = o.watch;
    w.device = o.device;
    if (auto st = c.watch(w); !st.ok()) return fail(st.error(), st.error().code == gc::Errc::refused ? 1 : 2);
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    const auto start = std::chrono::steady_clock::now();
    long long got = 0;
    int64_t t0 = 0;
    std::string last_state;
    while (!g_stop) {
        if (o.seconds > 0 &&
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >= o.seconds)
            break;
        auto item = c.next(200);
        if (!item.ok()) return fail(item.error(), 1);
        if (!*item) continue;
        if (auto* ev = std::get_if<gc::DeviceEvent>(&**item)) {
            std::printf("--- %s: %s (%s)\n", ev->device.c_str(), ev->state.c_str(), ev->message.c_str());
            last_state = ev->state;
            std::fflush(stdout);
            continue;
        }
        const auto& r = std::get<gc::Rate>(**item);
        if (o.json_out) {
            nlohmann::json j{{"class", "RATE"},
                             {"device", r.device},
                             {"seq", r.seq},
                             {"t_ns", r.t_ns},
                             {"gyro", {r.gyro[0], r.gyro[1], r.gyro[2]}},
                             {"bias", {r.bias[0], r.bias[1], r.bias[2]}},
                             {"bias_sigma", {r.bias_sigma[0], r.bias_sigma[1], r.bias_sigma[2]}},
                             {"state", r.state}};
            if (r.has_raw) j["raw"] = {r.raw[0], r.raw[1], r.raw[2]};
            if (r.has_gyro_sigma) j["gyro_sigma"] = {r.gyro_sigma[0], r.gyro_sigma[1], r.gyro_sigma[2]};
            if (r.has_accel) j["accel"] = {r.accel[0], r.accel[1], r.accel[2]};
            if (r.has_temp) j["temp_c"] = r.temp_c;
            if (!r.frame.empty()) j["frame"] = r.frame;
            if (r.realtime_ns) j["realtime_ns"] = r.realtime_ns;
            if (r.drops) j["drops"] = r.drops;
            std::puts(j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace).c_str());
            std::fflush(stdout);
        } else {
            if (t0 == 0) t0 = r.t_ns;
            if (r.state != last_state) {
                if (!last_state.empty())
                    std::printf("--- %s: %s -> %s\n", r.device.c_str(), last_state.c_str(), r.state.c_str());
                last_state = r.state;
            }
            print_rate(r, t0);
        }
        if (o.count > 0 && ++got >= o.count) break;
    }
    return 0;
}

// 0 reached, 1 timed out, 2 unknown device (or gyrod gone).
int run_wait(gc::Client& c, const Options& o) {
    auto st = c.wait_for_state(o.device, o.state, o.timeout_s > 0 ? o.timeout_s : 1e9);
    if (st.ok()) return 0;
    return fail(st.error(), st.error().code == gc::Errc::timeout ? 1 : 2);
}
// --- state show | export | import | forget ------------------------------------

int state_refused(const gc::Error& e, const Options& o) {
    if (o.json_out && e.code == gc::Errc::refused)
        std::puts(nlohmann::json{{"class", "ERROR"}, {"message", e.message}}
                      .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)
                      .c_str());
    return fail(e, e.code == gc::Errc::refused || e.code == gc::Errc::invalid_argument ? 1 : 2);
}

void print_stored(const gc::StoredCalibration& s) {
    if (s.state_json.empty()) {
        std::printf("%s  none stored (%s)\n", s.device.c_str(), s.message.empty() ? s.file.c_str() : s.message.c_str());
        return;
    }
    const auto j = nlohmann::json::parse(s.state_json, nullptr, false);
    const auto v = [&](const char* key, int i) {
        return j.contains(key) && j[key].is_array() && j[key].size() == 3 ? j[key][size_t(i)].get<double>() * 1e3 : 0.0;
    };
    const double unix_s = j.value("unix_s", 0.0);
    char when[32] = "?";
    const time_t t = time_t(unix_s);
    if (unix_s > 0) std::strftime(when, sizeof when, "%Y-%m-%d %H:%M:%S", std::localtime(&t));
    std::printf(
        "%s  %s\n  bias [%+.4f %+.4f %+.4f] +/- [%.4f %.4f %.4f] mrad/s, method %s, %zu boots remembered, saved %s\n",
        s.device.c_str(), s.file.c_str(), v("bias_rad_s", 0), v("bias_rad_s", 1), v("bias_rad_s", 2),
        v("sigma_rad_s", 0), v("sigma_rad_s", 1), v("sigma_rad_s", 2), j.value("method", std::string("?")).c_str(),
        j.contains("history") && j["history"].is_array() ? j["history"].size() : size_t(0), when);
}

int run_state_show_or_export(gc::Client& c, const Options& o, bool export_json) {
    auto got = c.stored_calibrations(o.device);
    if (!got.ok()) return state_refused(got.error(), o);
    if (!export_json) {
        for (const auto& s : *got) {
            if (o.json_out)
                std::puts(nlohmann::json{
                    {"device", s.device},
                    {"file", s.file},
                    {"state", s.state_json.empty() ? nlohmann::json(nullptr) : nlohmann::json::parse(s.state_json)}}
                              .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)
                              .c_str());
            else
                print_stored(s);
        }
        return 0;
    }
    // One device's state is its object; several are {"devices":[...]}. Import takes both.
    nlohmann::json out = nlohmann::json::array();
    for (const auto& s : *got)
        if (!s.state_json.empty()) out.push_back(nlohmann::json::parse(s.state_json));
    if (out.empty()) return fail({gc::Errc::refused, 0, "no stored calibration to export"}, 1);
    const std::string text = (o.device.empty() ? nlohmann::json{{"devices", out}} : out[0])
                                 .dump(2, ' ', false, nlohmann::json::error_handler_t::replace) +
                             "\n";
    if (o.file.empty() || o.file == "-") {
        std::fputs(text.c_str(), stdout);
    } else {
        std::ofstream f(o.file);
        if (!(f << text) || !f.flush()) return fail({gc::Errc::io, errno, "cannot write " + o.file}, 2);
    }
    return 0;
}

int run_state_import(gc::Client& c, const Options& o) {
    std::string text;
    if (o.file.empty() || o.file == "-") {
        text.assign(std::istreambuf_iterator<char>(std::cin), {});
    } else {
        std::ifstream f(o.file);
        if (!f) return fail({gc::Errc::io, errno, "cannot read " + o.file}, 2);
        text.assign(std::istreambuf_iterator<char>(f), {});
    }
    const auto j = nlohmann::json::parse(text, nullptr, false);
    std::vector<nlohmann::json> states;
    if (j.is_object() && j.contains("devices") && j["devices"].is_array())
        states.assign(j["devices"].begin(), j["devices"].end());
    else if (j.is_object())
        states.push_back(j);
    if (states.empty())
        return fail({gc::Errc::invalid_argument, 0, "not a state (a JSON object, or {\"devices\":[...]})"}, 1);
    if (!o.device.empty() && states.size() > 1)
        return fail({gc::Errc::invalid_argument, 0, "--device with a file of several devices"}, 1);
    for (const auto& s : states) {
        auto done = c.import_calibration(s.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), o.device);
        if (!done.ok()) return state_refused(done.error(), o);
        if (o.json_out)
            std::puts(nlohmann::json{{"class", "IMPORT"}, {"device", done->device}, {"file", done->file}}
                          .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)
                          .c_str());
        else
            std::printf("imported %s (%s); served at once as its prior\n", done->device.c_str(), done->file.c_str());
    }
    return 0;
}

int run_state_forget(gc::Client& c, const Options& o) {
    auto done = c.forget(o.device);
    if (!done.ok()) return state_refused(done.error(), o);
    for (const auto& id : *done) std::printf("forgot %s; it calibrates from scratch\n", id.c_str());
    return 0;
}
// One number of a SAMPLE line as the recording writes it: every digit, or nan.
void put_number(std::FILE* out, const nlohmann::json& v) {
    if (v.is_number())
        std::fprintf(out, ",%.17g", v.get<double>());
    else
        std::fputs(",nan", out);  // non-finite on the wire: file: skips and counts it, as gyrod did
}

// What gyrod received from one device, as a CSV that file: replays
// (docs/recording.md): t_ns, gyro, then accel and temp when the device has them.
int run_record(gc::Client& c, const Options& o) {
    auto devices = c.devices();
    if (!devices.ok()) return fail(devices.error(), 2);
    std::vector<std::string> real;
    for (const auto& d : *devices)
        if (d.source.rfind("virtual:", 0) != 0) real.push_back(d.id);
    std::string device = o.device;
    if (device.empty()) {
        if (real.size() != 1)
            return fail({gc::Errc::invalid_argument, 0,
                         "gyrod serves " + std::to_string(real.size()) + " devices: choose one with --device"},
                        1);
        device = real.front();
    } else if (std::find(real.begin(), real.end(), device) == real.end()) {
        return fail({gc::Errc::invalid_argument, 0,
                     "no device \"" + device + "\" with samples of its own (a virtual device records by its members)"},
                    1);
    }
    std::FILE* out = o.file == "-" ? stdout : std::fopen(o.file.c_str(), "w");
    if (!out) return fail({gc::Errc::io, errno, o.file + ": " + std::strerror(errno)}, 1);
    const nlohmann::json req{{"cmd", "watch"}, {"device", device}, {"samples", true}};
    if (auto st = c.request(req.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), "WATCH", 5000);
        !st.ok())
        return fail(st.error(), st.error().code == gc::Errc::refused ? 1 : 2);
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    const auto start = std::chrono::steady_clock::now();
    bool header = false, with_accel = false, with_temp = false;
    uint64_t samples = 0, drops = 0;
    while (!g_stop) {
        if (o.seconds > 0 &&
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >= o.seconds)
            break;
        auto line = c.connection().read_line(200);
        if (!line.ok()) {
            if (line.error().code == gc::Errc::closed) break;
            return fail(line.error(), 1);
        }
        if (!*line) continue;
        const auto j = nlohmann::json::parse(**line, nullptr, false);
        if (!j.is_object() || j.value("class", "") != "SAMPLE") continue;
        if (!header) {  // the columns from the first sample: a device has accel and temperature or not
            with_accel = j.contains("accel");
            with_temp = j.contains("temp_c");
            std::fputs("t_ns,gyro_x (rad/s),gyro_y (rad/s),gyro_z (rad/s)", out);
            if (with_accel) std::fputs(",accel_x (m/s^2),accel_y (m/s^2),accel_z (m/s^2)", out);
            if (with_temp) std::fputs(",temp (degC)", out);
            std::fputc('\n', out);
            header = true;
        }
        std::fprintf(out, "%lld", (long long)j.value("t_ns", int64_t(0)));
        for (int a = 0; a < 3; ++a) put_number(out, j["gyro"][a]);
        if (with_accel) {
            if (j.contains("accel"))
                for (int a = 0; a < 3; ++a) put_number(out, j["accel"][a]);
            else
                std::fputs(",,,", out);  // no current accel reading for this sample
        }
        if (with_temp) {
            if (j.contains("temp_c"))
                put_number(out, j["temp_c"]);
            else
                std::fputc(',', out);
        }
        std::fputc('\n', out);
        ++samples;
        drops = j.value("drops", drops);
    }
    const bool write_failed = std::ferror(out) != 0;
    if (out != stdout && std::fclose(out) != 0)
        return fail({gc::Errc::io, errno, o.file + ": " + std::strerror(errno)}, 1);
    if (write_failed) return fail({gc::Errc::io, 0, o.file + ": write failed"}, 1);
    std::fprintf(stderr, "gyroctl: recorded %llu samples of %s%s\n", (unsigned long long)samples, device.c_str(),
                 drops ? (", " + std::to_string(drops) + " lost: read too slowly").c_str() : "");
    return drops ? 1 : 0;
}
}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"gyroctl - control and watch gyrod"};
    app.set_version_flag("--version", std::string("gyroctl ") + GYROD_VERSION_FULL);
    Options o;
    app.add_option("--socket", o.socket_path, "gyrod socket")->capture_default_str();
    app.add_flag("--json", o.json_out, "print the raw JSON lines");
    app.require_subcommand(1);
    auto* watch = app.add_subcommand("watch", "stream corrected rates");
    watch->add_option("--rate", o.watch.rate_hz, "decimate to this many lines per second (averaging)");
    watch->add_flag("--raw", o.watch.raw, "include uncorrected rates");
    watch->add_option("--device", o.device, "only this device");
    watch->add_option("--count", o.count, "stop after this many RATE lines");
    watch->add_option("--seconds", o.seconds, "stop after this long");
    auto* record = app.add_subcommand("record", "write what gyrod receives from a device, for file: to replay");
    record->add_option("--device", o.device, "this device (needed when gyrod serves several)");
    record->add_option("--seconds", o.seconds, "stop after this long (default: at Ctrl-C)");
    record->add_option("--output,-o", o.file, "the CSV to write (-: standard output)")->required();
    auto* status = app.add_subcommand("status", "daemon and device status");
    status->add_option("--device", o.device, "only this device");
    app.add_subcommand("devices", "list devices");
    auto* recal = app.add_subcommand("recalibrate", "restart calibration");
    recal->add_option("--device", o.device, "only this device");
    app.add_subcommand("reload", "gyrod reads its configuration again and applies it");
    auto* wait = app.add_subcommand(
        "wait", "wait until the devices reach a state: exit 0, 1 on timeout, 2 when gyrod cannot be reached");
    wait->add_option("--device", o.device, "only this device (default: every device)");
    wait->add_option("--state", o.state, "calibrated (which moving and tracking also count as), or any state")
        ->capture_default_str();
    wait->add_option("--timeout", o.timeout_s, "give up after this long, s (0: never)")->capture_default_str();
    auto* state = app.add_subcommand("state", "the calibration gyrod keeps: show, export, import, forget");
    state->require_subcommand(1);
    auto* show = state->add_subcommand("show", "the stored calibration of each device");
    show->add_option("--device", o.device, "only this device");
    auto* exp = state->add_subcommand("export", "the stored calibration as JSON, for import elsewhere");
    exp->add_option("--device", o.device, "only this device (prints its object)");
    exp->add_option("--output,-o", o.file, "write to this file (default: standard output)");
    auto* imp = state->add_subcommand("import", "store a calibration and serve it at once");
    imp->add_option("file", o.file, "the JSON to import (default or -: standard input)");
    imp->add_option("--device", o.device, "onto this device instead of the one the state names");
    auto* forget = state->add_subcommand("forget", "drop the stored calibration; calibrate from scratch");
    forget->add_option("--device", o.device, "only this device (default: every device)");
    CLI11_PARSE(app, argc, argv);

    auto c = gc::Client::connect(o.socket_path);
    if (!c.ok()) return fail(c.error(), 2);
    if (o.json_out)
        std::printf("{\"class\":\"VERSION\",\"release\":\"%s\",\"proto\":%d}\n", c->version().release.c_str(),
                    c->version().proto);
    const std::string cmd = app.get_subcommands().front()->get_name();
    if (cmd == "watch") return run_watch(*c, o);
    if (cmd == "record") return run_record(*c, o);
    if (cmd == "wait") return run_wait(*c, o);
    if (cmd == "state") {
        const std::string sub = state->get_subcommands().front()->get_name();
        if (sub == "import") return run_state_import(*c, o);
        if (sub == "forget") return run_state_forget(*c, o);
        return run_state_show_or_export(*c, o, sub == "export");
    }
    return run_request(*c, cmd, o);
}
