// gyroctl: talk to gyrod. watch | record | status | devices | recalibrate |
// reload | wait | state show|export|import|forget. Text for people, in a
// stable layout; --json for programs: exactly the subcommand's answer, one
// JSON document or JSON lines, nothing else. Built on libgyrod-client.
//
// Exit codes, one table for every subcommand (sysexits.h where it has one):
//   0 done; 1 the condition was not met (gyrod refused, an unknown device, a
//   wait that timed out or cannot succeed); 2 gyrod cannot be reached or went
//   away; 64 usage; 65 input that is not what it should be (state import);
//   66 an input file that cannot be read; 73 an output file that cannot be written.
#include <signal.h>

#include <gyrod/client.h>
#include <gyrod/version.h>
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

#include "tools/command_line.h"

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

constexpr int kNotMet = 1, kNoGyrod = 2, kUsage = 64, kDataError = 65, kNoInput = 66, kCannotCreate = 73;

// The exit code of a client error: not met, or gyrod not there.
int code_of(const gc::Error& e) {
    switch (e.code) {
        case gc::Errc::timeout:
        case gc::Errc::refused: return kNotMet;
        case gc::Errc::invalid_argument: return kDataError;
        default: return kNoGyrod;  // connect_failed, closed, io, protocol, version_mismatch
    }
}

int fail(const gc::Error& e, int code) {
    std::fprintf(stderr, "gyroctl: %s\n", e.message.c_str());
    return code;
}
int fail(const gc::Error& e) { return fail(e, code_of(e)); }

std::string dump(const nlohmann::json& j) { return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace); }

// An ERROR the request got, as a JSON line under --json; its exit code.
int refused(const gc::Error& e, const Options& o) {
    if (o.json_out && e.code == gc::Errc::refused)
        std::puts(dump({{"class", "ERROR"}, {"message", e.message}}).c_str());
    return fail(e);
}

std::string plural(unsigned long long n, const char* one, const char* many) {
    return std::to_string(n) + " " + (n == 1 ? one : many);
}

// Every figure in mrad/s, so a line reads in one unit.
void print_rate(const gc::Rate& r, int64_t t0_ns, bool raw) {
    char raw_part[96] = "";
    if (raw && r.has_raw)
        std::snprintf(raw_part, sizeof raw_part, "  raw [%+9.3f %+9.3f %+9.3f]", r.raw[0] * 1e3, r.raw[1] * 1e3,
                      r.raw[2] * 1e3);
    std::printf(
        "%-14s %-13s t=%9.3f s  gyro [%+9.3f %+9.3f %+9.3f]%s  bias [%+8.4f %+8.4f %+8.4f] "
        "+/- [%.4f %.4f %.4f] mrad/s%s\n",
        r.device.c_str(), r.state.c_str(), double(r.t_ns - t0_ns) * 1e-9, r.gyro[0] * 1e3, r.gyro[1] * 1e3,
        r.gyro[2] * 1e3, raw_part, r.bias[0] * 1e3, r.bias[1] * 1e3, r.bias[2] * 1e3, r.bias_sigma[0] * 1e3,
        r.bias_sigma[1] * 1e3, r.bias_sigma[2] * 1e3, r.drops ? (" drops=" + std::to_string(r.drops)).c_str() : "");
    std::fflush(stdout);
}

void print_status(const gc::DaemonStatus& s) {
    std::printf("uptime %.1f s, %s, %s, %s, %s%s\n", s.uptime_s, plural(s.clients, "client", "clients").c_str(),
                plural(s.drops, "drop", "drops").c_str(), plural(s.state_writes, "state write", "state writes").c_str(),
                plural(s.state_write_errors, "write error", "write errors").c_str(),
                s.state_unsaved_devices > 0 ? " (newest state NOT saved, retrying)" : "");
    for (const auto& d : s.devices) {
        std::printf("%s  %s\n  state %s, method %s, still %.2f/%.2f s\n", d.id.c_str(), d.source.c_str(),
                    d.state.c_str(), d.method.c_str(), d.still_s, d.calib_window_s);
        if (std::isfinite(d.bias_sigma[0]))
            std::printf("  bias [%+.4f %+.4f %+.4f] +/- [%.4f %.4f %.4f] mrad/s\n", d.bias[0] * 1e3, d.bias[1] * 1e3,
                        d.bias[2] * 1e3, d.bias_sigma[0] * 1e3, d.bias_sigma[1] * 1e3, d.bias_sigma[2] * 1e3);
        else
            std::printf("  bias not known yet (no data)\n");
        std::printf("  rate %.1f Hz (measured %.1f), samples %llu, gaps %llu, non-finite %llu\n", d.rate_hz,
                    d.rate_measured_hz, (unsigned long long)d.samples, (unsigned long long)d.gaps,
                    (unsigned long long)d.nonfinite);
        if ((d.state == "no-data" || d.state == "ended") && !d.last_error.empty())
            std::printf("  %s: %s\n", d.state == "ended" ? "ended" : "no data", d.last_error.c_str());
    }
}

void print_list(const char* what, const nlohmann::json& ids) {
    if (!ids.is_array() || ids.empty()) return;
    std::string names;
    for (const auto& id : ids) names += (names.empty() ? "" : ", ") + (id.is_string() ? id.get<std::string>() : "?");
    std::printf("%s: %s\n", what, names.c_str());
}

// One request and its reply line: status, devices, recalibrate, reload.
int run_request(gc::Client& c, const std::string& cmd, const Options& o) {
    nlohmann::json req{{"cmd", cmd}};
    if (!o.device.empty()) req["device"] = o.device;
    const char* reply = cmd == "status"    ? "STATUS"
                        : cmd == "devices" ? "DEVICES"
                        : cmd == "reload"  ? "RELOAD"
                                           : "RECALIBRATE";
    auto line = c.request(dump(req), reply, cmd == "reload" ? 15000 : 5000);
    if (!line.ok()) return refused(line.error(), o);
    if (o.json_out) {
        std::puts(line->c_str());
        return 0;
    }
    const auto j = nlohmann::json::parse(*line, nullptr, false);
    if (cmd == "status") {
        auto s = c.status(o.device);
        if (!s.ok()) return fail(s.error());
        print_status(*s);
    } else if (cmd == "devices") {
        auto devices = c.devices();
        if (!devices.ok()) return fail(devices.error());
        std::printf("%-32s %5s %9s  %-24s %s\n", "DEVICE", "INDEX", "RATE_HZ", "FRAME", "SOURCE");
        for (const auto& d : *devices)
            std::printf("%-32s %5d %9.1f  %-24s %s\n", d.id.c_str(), d.index, d.rate_hz,
                        (d.frame.empty() ? d.id : d.frame).c_str(), d.source.c_str());
    } else if (cmd == "recalibrate") {
        for (const auto& id : j.is_object() ? j.value("devices", nlohmann::json::array()) : nlohmann::json::array())
            std::printf("recalibrating %s\n", id.is_string() ? id.get<std::string>().c_str() : "?");
    } else {  // reload
        std::printf("configuration reloaded\n");
        if (j.is_object())
            for (const char* what : {"added", "removed", "restarted", "unchanged", "needs_restart"})
                print_list(what, j.value(what, nlohmann::json::array()));
    }
    return 0;
}

int run_watch(gc::Client& c, const Options& o) {
    gc::WatchOptions w = o.watch;
    w.device = o.device;
    if (auto st = c.watch(w); !st.ok()) return refused(st.error(), o);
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
        if (!item.ok()) return fail(item.error(), kNoGyrod);
        if (!*item) continue;
        if (auto* ev = std::get_if<gc::DeviceEvent>(&**item)) {
            if (o.json_out)
                std::puts(
                    dump({{"class", "DEVICE"}, {"device", ev->device}, {"state", ev->state}, {"message", ev->message}})
                        .c_str());
            else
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
            std::puts(dump(j).c_str());
            std::fflush(stdout);
        } else {
            if (t0 == 0) t0 = r.t_ns;
            if (r.state != last_state) {
                if (!last_state.empty())
                    std::printf("--- %s: %s -> %s\n", r.device.c_str(), last_state.c_str(), r.state.c_str());
                last_state = r.state;
            }
            print_rate(r, t0, o.watch.raw);
        }
        if (o.count > 0 && ++got >= o.count) break;
    }
    return 0;
}

// 0 reached; 1 timed out, an unknown device or one that ended; 2 gyrod gone.
int run_wait(gc::Client& c, const Options& o) {
    auto st = c.wait_for_state(o.device, o.state, o.timeout_s > 0 ? o.timeout_s : 1e9);
    if (o.json_out)
        std::puts(dump({{"class", "WAIT"},
                        {"device", o.device.empty() ? nlohmann::json(nullptr) : nlohmann::json(o.device)},
                        {"state", o.state},
                        {"reached", st.ok()},
                        {"message", st.ok() ? std::string() : st.error().message}})
                      .c_str());
    if (st.ok()) return 0;
    return fail(st.error());
}
// --- state show | export | import | forget ------------------------------------

int state_refused(const gc::Error& e, const Options& o) { return refused(e, o); }

void print_stored(const gc::StoredCalibration& s) {
    if (s.state_json.empty()) {
        if (s.message.empty())
            std::printf("%s  none stored (%s)\n", s.device.c_str(), s.file.c_str());
        else
            std::printf("%s  %s\n", s.device.c_str(), s.message.c_str());  // gyrod's own words: "no stored state ..."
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
                std::puts(dump({{"device", s.device},
                                {"file", s.file},
                                {"state", s.state_json.empty() ? nlohmann::json(nullptr)
                                                               : nlohmann::json::parse(s.state_json, nullptr, false)}})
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
    if (out.empty()) return fail({gc::Errc::refused, 0, "no stored calibration to export"}, kNotMet);
    const std::string text = (o.device.empty() ? nlohmann::json{{"devices", out}} : out[0])
                                 .dump(2, ' ', false, nlohmann::json::error_handler_t::replace) +
                             "\n";
    if (o.file.empty() || o.file == "-") {
        std::fputs(text.c_str(), stdout);
    } else {
        std::ofstream f(o.file);
        if (!(f << text) || !f.flush()) return fail({gc::Errc::io, errno, "cannot write " + o.file}, kCannotCreate);
    }
    return 0;
}

int run_state_import(gc::Client& c, const Options& o) {
    std::string text;
    if (o.file.empty() || o.file == "-") {
        text.assign(std::istreambuf_iterator<char>(std::cin), {});
    } else {
        std::ifstream f(o.file);
        if (!f) return fail({gc::Errc::io, errno, "cannot read " + o.file}, kNoInput);
        text.assign(std::istreambuf_iterator<char>(f), {});
    }
    const auto j = nlohmann::json::parse(text, nullptr, false);
    std::vector<nlohmann::json> states;
    if (j.is_object() && j.contains("devices") && j["devices"].is_array())
        states.assign(j["devices"].begin(), j["devices"].end());
    else if (j.is_object())
        states.push_back(j);
    if (states.empty())
        return fail({gc::Errc::invalid_argument, 0, "not a state (a JSON object, or {\"devices\":[...]})"}, kDataError);
    if (!o.device.empty() && states.size() > 1)
        return fail({gc::Errc::invalid_argument, 0, "--device with a file of several devices"}, kUsage);
    for (const auto& s : states) {
        auto done = c.import_calibration(s.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), o.device);
        if (!done.ok()) return state_refused(done.error(), o);
        if (o.json_out)
            std::puts(dump({{"class", "IMPORT"}, {"device", done->device}, {"file", done->file}}).c_str());
        else
            std::printf("imported %s (%s); served at once as its prior\n", done->device.c_str(), done->file.c_str());
    }
    return 0;
}

int run_state_forget(gc::Client& c, const Options& o) {
    auto done = c.forget(o.device);
    if (!done.ok()) return state_refused(done.error(), o);
    if (o.json_out) {
        std::puts(dump({{"class", "FORGET"}, {"devices", *done}}).c_str());
        return 0;
    }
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
    if (!devices.ok()) return fail(devices.error());
    std::vector<std::string> real;
    for (const auto& d : *devices)
        if (d.source.rfind("virtual:", 0) != 0) real.push_back(d.id);
    std::string device = o.device;
    if (device.empty()) {
        if (real.size() != 1)
            return fail({gc::Errc::invalid_argument, 0,
                         "gyrod serves " + std::to_string(real.size()) + " devices: choose one with --device"},
                        kUsage);
        device = real.front();
    } else if (std::find(real.begin(), real.end(), device) == real.end()) {
        return fail({gc::Errc::invalid_argument, 0,
                     "no device \"" + device + "\" with samples of its own (a virtual device records by its members)"},
                    kNotMet);
    }
    std::FILE* out = o.file == "-" ? stdout : std::fopen(o.file.c_str(), "w");
    if (!out) return fail({gc::Errc::io, errno, o.file + ": " + std::strerror(errno)}, kCannotCreate);
    const nlohmann::json req{{"cmd", "watch"}, {"device", device}, {"samples", true}};
    if (auto st = c.request(dump(req), "WATCH", 5000); !st.ok()) return fail(st.error());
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
            return fail(line.error(), kNoGyrod);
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
        return fail({gc::Errc::io, errno, o.file + ": " + std::strerror(errno)}, kCannotCreate);
    if (write_failed) return fail({gc::Errc::io, 0, o.file + ": write failed"}, kCannotCreate);
    std::fprintf(stderr, "gyroctl: recorded %llu samples of %s%s\n", (unsigned long long)samples, device.c_str(),
                 drops ? (", " + std::to_string(drops) + " lost: read too slowly").c_str() : "");
    return drops ? kNotMet : 0;
}

// A finite number above lo (> lo, or >= lo when inclusive): a range check lets NaN through.
gyrod::cli::Validator finite_above(double lo, bool inclusive) {
    return gyrod::cli::Validator(
        [lo, inclusive](std::string& text) -> std::string {
            char* end = nullptr;
            const double v = std::strtod(text.c_str(), &end);
            if (end == text.c_str() || *end != '\0' || !std::isfinite(v) || v < lo || (!inclusive && v == lo))
                return "Value " + text + " is not a number " + (inclusive ? ">= " : "> ") + std::to_string(lo);
            return std::string();
        },
        inclusive ? "NUMBER >= 0" : "NUMBER > 0");
}
}  // namespace

int main(int argc, char** argv) {
    gyrod::cli::App app{"gyroctl - control and watch gyrod"};
    app.set_version_flag("--version", std::string("gyroctl ") + GYROD_VERSION_FULL);
    Options o;
    app.add_option("--socket", o.socket_path, "gyrod socket")->capture_default_str();
    app.add_flag("--json", o.json_out, "print the subcommand's answer as JSON (one document, or JSON lines)");
    app.require_subcommand(1);
    auto* watch = app.add_subcommand("watch", "stream corrected rates");
    watch->add_option("--rate", o.watch.rate_hz, "decimate to this many lines per second (averaging)")
        ->check(finite_above(0, false));
    watch->add_flag("--raw", o.watch.raw, "include uncorrected rates");
    watch->add_option("--device", o.device, "only this device");
    watch->add_option("--count", o.count, "stop after this many RATE lines (default: no limit)")
        ->check(gyrod::cli::positive_number());
    watch->add_option("--seconds", o.seconds, "stop after this long (default: no limit)")
        ->check(finite_above(0, false));
    auto* record = app.add_subcommand("record", "write what gyrod receives from a device, for file: to replay");
    record->add_option("--device", o.device, "this device (needed when gyrod serves several)");
    record->add_option("--seconds", o.seconds, "stop after this long (default: at Ctrl-C)")
        ->check(finite_above(0, false));
    record->add_option("--output,-o", o.file, "the CSV to write (-: standard output)")->required();
    auto* status = app.add_subcommand("status", "daemon and device status");
    status->add_option("--device", o.device, "only this device");
    app.add_subcommand("devices", "list devices");
    auto* recal = app.add_subcommand("recalibrate", "restart calibration");
    recal->add_option("--device", o.device, "only this device");
    app.add_subcommand("reload", "gyrod reads its configuration again and applies it");
    auto* wait = app.add_subcommand(
        "wait", "wait until the devices reach a state: exit 0, 1 when they do not, 2 when gyrod cannot be reached");
    wait->add_option("--device", o.device, "only this device (default: every device)");
    wait->add_option("--state", o.state, "calibrated (which moving and tracking also count as), or any state")
        ->check(gyrod::cli::is_member(
            {"calibrated", "prior", "waiting-still", "calibrating", "moving", "tracking", "no-data"}))
        ->capture_default_str();
    wait->add_option("--timeout", o.timeout_s, "give up after this long, s (0: never)")
        ->check(finite_above(0, true))
        ->capture_default_str();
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
    if (const gyrod::cli::Parsed parsed = app.parse(argc, argv); parsed.stop)
        return parsed.usage_error ? kUsage : parsed.exit_code;

    auto c = gc::Client::connect(o.socket_path);
    if (!c.ok()) return fail(c.error(), kNoGyrod);
    const std::string cmd = app.chosen_subcommand();
    if (cmd == "watch") return run_watch(*c, o);
    if (cmd == "record") return run_record(*c, o);
    if (cmd == "wait") return run_wait(*c, o);
    if (cmd == "state") {
        const std::string sub = state->chosen_subcommand();
        if (sub == "import") return run_state_import(*c, o);
        if (sub == "forget") return run_state_forget(*c, o);
        return run_state_show_or_export(*c, o, sub == "export");
    }
    return run_request(*c, cmd, o);
}
