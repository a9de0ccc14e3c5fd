// gyroctl: talk to gyrod. watch | status | devices | recalibrate, --json for raw lines.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "daemon/client.h"

namespace {
volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

void print_rate(const gyrod::client::Rate& r, int64_t t0_ns) {
    std::printf(
        "%-14s %-13s t=%9.3f s  gyro [%+9.5f %+9.5f %+9.5f] rad/s  bias [%+8.3f %+8.3f %+8.3f] "
        "+/- [%.3f %.3f %.3f] mrad/s%s\n",
        r.device.c_str(), r.state.c_str(), double(r.t_ns - t0_ns) * 1e-9, r.gyro[0], r.gyro[1], r.gyro[2],
        r.bias[0] * 1e3, r.bias[1] * 1e3, r.bias[2] * 1e3, r.bias_sigma[0] * 1e3, r.bias_sigma[1] * 1e3,
        r.bias_sigma[2] * 1e3, r.drops ? (" drops=" + std::to_string(r.drops)).c_str() : "");
    std::fflush(stdout);
}

void print_status(const std::string& line) {
    const auto j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded()) {
        std::puts(line.c_str());
        return;
    }
    std::printf("uptime %.1f s, %d clients, %llu drops, %llu state writes, %llu write errors%s\n",
                j.value("uptime_s", 0.0), j.value("clients", 0), (unsigned long long)j.value("drops", 0ull),
                (unsigned long long)j.value("state_writes", 0ull),
                (unsigned long long)j.value("state_write_errors", 0ull),
                j.value("state_unsaved_devices", 0) > 0 ? " (newest state NOT saved, retrying)" : "");
    for (const auto& d : j.value("devices", nlohmann::json::array())) {
        const auto b = d.value("bias", std::vector<double>{0, 0, 0});
        const auto s = d.value("bias_sigma", std::vector<double>{0, 0, 0});
        std::printf(
            "%s  %s  (%s)\n  state %s, method %s, still %.2f/%.2f s\n"
            "  bias [%+.4f %+.4f %+.4f] +/- [%.4f %.4f %.4f] mrad/s\n"
            "  rate %.1f Hz (measured %.1f), samples %llu, gaps %llu, non-finite %llu\n",
            d.value("device", "").c_str(), d.value("source", "").c_str(), d.value("method", "").c_str(),
            d.value("state", "").c_str(), d.value("method", "").c_str(), d.value("still_s", 0.0),
            d.value("calib_window_s", 0.0), b[0] * 1e3, b[1] * 1e3, b[2] * 1e3, s[0] * 1e3, s[1] * 1e3, s[2] * 1e3,
            d.value("rate_hz", 0.0), d.value("rate_measured_hz", 0.0), (unsigned long long)d.value("samples", 0ull),
            (unsigned long long)d.value("gaps", 0ull), (unsigned long long)d.value("nonfinite", 0ull));
    }
}
}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"gyroctl - control and watch gyrod"};
    std::string socket_path = "/run/gyrod/gyrod.sock";
    bool json_out = false;
    app.add_option("--socket", socket_path, "gyrod socket")->capture_default_str();
    app.add_flag("--json", json_out, "print the raw JSON lines");
    app.require_subcommand(1);
    auto* watch = app.add_subcommand("watch", "stream corrected rates");
    double rate = 0, seconds = 0;
    long long count = 0;
    bool raw = false;
    std::string device;
    watch->add_option("--rate", rate, "decimate to this many lines per second (averaging)");
    watch->add_flag("--raw", raw, "include uncorrected rates");
    watch->add_option("--device", device, "only this device");
    watch->add_option("--count", count, "stop after this many RATE lines");
    watch->add_option("--seconds", seconds, "stop after this long");
    auto* status = app.add_subcommand("status", "daemon and device status");
    status->add_option("--device", device, "only this device");
    app.add_subcommand("devices", "list devices");
    auto* recal = app.add_subcommand("recalibrate", "restart calibration");
    recal->add_option("--device", device, "only this device");
    CLI11_PARSE(app, argc, argv);

    auto conn = gyrod::client::Connection::connect(socket_path);
    if (!conn.ok()) {
        std::fprintf(stderr, "gyroctl: cannot connect: %s\n", conn.error().message.c_str());
        return 2;
    }
    auto version = conn->read_line(2000);
    if (!version.ok() || !*version) {
        std::fprintf(stderr, "gyroctl: no VERSION from gyrod\n");
        return 2;
    }
    if (json_out) std::puts((*version)->c_str());

    nlohmann::json req;
    const std::string cmd = app.get_subcommands().front()->get_name();
    req["cmd"] = cmd;
    if (!device.empty()) req["device"] = device;
    if (cmd == "watch") {
        if (rate > 0) req["rate"] = rate;
        if (raw) req["raw"] = true;
    }
    if (auto st = conn->send(req.dump()); !st.ok()) {
        std::fprintf(stderr, "gyroctl: %s\n", st.error().message.c_str());
        return 2;
    }
    if (cmd != "watch") {
        auto line = conn->read_line(5000);
        if (!line.ok() || !*line) {
            std::fprintf(stderr, "gyroctl: no reply\n");
            return 2;
        }
        const std::string cls = gyrod::client::line_class(**line);
        if (json_out || cls != "STATUS")
            std::puts((*line)->c_str());
        else
            print_status(**line);
        return cls == "ERROR" ? 1 : 0;
    }
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    const auto start = std::chrono::steady_clock::now();
    long long got = 0;
    int64_t t0 = 0;
    std::string last_state;
    while (!g_stop) {
        if (seconds > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >= seconds)
            break;
        auto line = conn->read_line(200);
        if (!line.ok()) {
            std::fprintf(stderr, "gyroctl: %s\n", line.error().message.c_str());
            return 1;
        }
        if (!*line) continue;
        if (json_out) {
            std::puts((*line)->c_str());
            std::fflush(stdout);
            if (gyrod::client::line_class(**line) == "RATE" && count > 0 && ++got >= count) break;
            continue;
        }
        auto r = gyrod::client::parse_rate(**line);
        if (!r) {
            const std::string cls = gyrod::client::line_class(**line);
            if (cls == "ERROR") std::fprintf(stderr, "gyroctl: %s\n", (*line)->c_str());
            if (cls == "DEVICE") {
                const auto j = nlohmann::json::parse(**line, nullptr, false);
                if (!j.is_discarded())
                    std::printf("--- %s: %s (%s)\n", j.value("device", "").c_str(), j.value("state", "").c_str(),
                                j.value("message", "").c_str());
                last_state = j.is_discarded() ? last_state : j.value("state", last_state);
                std::fflush(stdout);
            }
            continue;
        }
        if (t0 == 0) t0 = r->t_ns;
        if (r->state != last_state) {
            if (!last_state.empty())
                std::printf("--- %s: %s -> %s\n", r->device.c_str(), last_state.c_str(), r->state.c_str());
            last_state = r->state;
        }
        print_rate(*r, t0);
        if (count > 0 && ++got >= count) break;
    }
    return 0;
}
