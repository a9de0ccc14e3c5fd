// gyro-fake-iio: a fake IIO gyro, streamed from sim:, for trying gyrod (or
// iio_info, iio_readdev) without hardware. Runs COMMAND inside a private mount
// namespace where the fake is /sys/bus/iio/devices/iio:device0 and
// /dev/iio:device0; the host's sysfs and /dev are untouched. Needs root.
//
//   sudo gyro-fake-iio --type be:s16/16>>0 -- gyrod --source iio: --socket /tmp/g.sock --state-dir /tmp/gs
//
// Control lines (from --control FIFO, else stdin): stall, resume, remove,
// restore, restore-unbuffered (back with only _raw files), stall-accel and
// resume-accel (the --accel-device), quit. Exits with COMMAND's status.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gyrod/version.h>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "drivers/fake_iio.h"
#include "tools/command_line.h"

namespace {
volatile sig_atomic_t g_signal = 0;
void on_signal(int s) { g_signal = s; }

bool parse_type(const std::string& text, gyrod::ScanType& out) {
    auto t = gyrod::parse_scan_type(text);
    if (!t.ok()) {
        std::fprintf(stderr, "gyro-fake-iio: %s\n", t.error().message.c_str());
        return false;
    }
    out = *t;
    return true;
}
struct Args {
    gyrod::FakeIioConfig cfg;
    std::string gyro_type = "le:s16/16>>0", accel_type = "le:s16/16>>0", mount, control, root, accel_device;
    bool no_accel = false, no_timestamp = false, no_buffer = false, fixed_clock = false, absent = false;
    double accel_delay_ms = 0;
    std::vector<std::string> command;
};

void add_args(gyrod::cli::App& app, Args& a) {
    gyrod::FakeIioConfig& cfg = a.cfg;
    app.add_option("--name", cfg.name, "device name")->capture_default_str();
    app.add_option("--label", cfg.label, "device label (none by default)");
    app.add_option("--parent", cfg.parent, "bus address of the parent device, e.g. 1-0068 (none by default)");
    app.add_option("--sim", cfg.sim_uri, "what the device measures; its rate= is the device's rate")
        ->capture_default_str();
    app.add_option("--type", a.gyro_type, "anglvel scan type, as the kernel prints it")->capture_default_str();
    app.add_option("--accel-type", a.accel_type, "accel scan type")->capture_default_str();
    app.add_option("--scale", cfg.gyro_scale, "anglvel scale, rad/s per LSB")->capture_default_str();
    app.add_option("--scale-text", cfg.gyro_scale_text,
                   "write this text as the scale instead (to test bad sysfs values)");
    app.add_flag("--per-axis-scale", cfg.per_axis_scale, "in_anglvel_{x,y,z}_scale instead of in_anglvel_scale");
    app.add_option("--offset", cfg.gyro_offset, "anglvel offset, LSB")->capture_default_str();
    app.add_option("--mount", a.mount, "mount matrix 'a, b, c; d, e, f; g, h, i' (sensor -> body)");
    app.add_option("--mount-attr", cfg.mount_attr, "attribute holding it: in_anglvel_mount_matrix, mount_matrix, or ''")
        ->capture_default_str();
    app.add_flag("--no-accel", a.no_accel, "no accel channels");
    app.add_flag("--temp", cfg.with_temp, "a temperature channel");
    app.add_flag("--no-timestamp", a.no_timestamp, "no timestamp channel");
    app.add_flag("--no-buffer", a.no_buffer, "no buffer support: _raw attributes only");
    app.add_flag("--fixed-clock", a.fixed_clock, "no current_timestamp_clock: timestamps on CLOCK_REALTIME");
    app.add_option("--trigger", cfg.trigger_name, "also create a trigger device of this name");
    app.add_option(
        "--rates-available", cfg.rates_available,
        "sampling_frequency_available text, e.g. '50 100 200 400' or '[10 10 400]' (default: the sim's rate)");
    app.add_option("--accel-device", a.accel_device,
                   "put the accel channels on a second device of this name (iio:device1), as split IMU drivers do");
    app.add_option("--control", a.control, "FIFO to read control lines from (default: stdin)");
    app.add_option("--accel-delay-ms", a.accel_delay_ms,
                   "the --accel-device's scans reach the reader this late, as on a loaded machine (ms)");
    app.add_flag("--absent", a.absent, "the gyro is not there at start: it appears at the first 'restore'");
    app.add_option("--root", a.root,
                   "build the fake under DIR/sys/bus/iio/devices and DIR/dev in this mount namespace, for a root of "
                   "the caller's own (a boot test's); no private namespace")
        ->type_name("DIR");
    app.add_option("command", a.command, "command to run beside the fake device (after --)")->required();
    app.positionals_at_end();
}

// The flags into the device's configuration; 2 (usage) on a bad value, else 0.
int finish_config(Args& a) {
    gyrod::FakeIioConfig& cfg = a.cfg;
    if (!parse_type(a.gyro_type, cfg.gyro_type) || !parse_type(a.accel_type, cfg.accel_type)) return 2;
    cfg.with_accel = !a.no_accel;
    cfg.with_timestamp = !a.no_timestamp;
    cfg.buffered = !a.no_buffer;
    cfg.timestamp_clock_writable = !a.fixed_clock;
    if (a.mount.empty()) return 0;
    auto m = gyrod::parse_mount_matrix(a.mount);
    if (!m.ok()) {
        std::fprintf(stderr, "gyro-fake-iio: --mount: %s\n", m.error().message.c_str());
        return 2;
    }
    cfg.mount = *m;
    return 0;
}

// A root of the caller's own, or a private mount namespace; 77 (skipped) when none can be had.
int enter_root(Args& a) {
    if (a.root.empty()) {
        if (auto st = gyrod::FakeIioDevice::enter_private_namespace(); !st.ok()) {
            std::fprintf(stderr, "gyro-fake-iio: %s\n", st.error().message.c_str());
            return 77;  // the test harness's "skipped"
        }
        return 0;
    }
    a.cfg.sysfs_root = a.root + "/sys/bus/iio/devices";
    a.cfg.dev_root = a.root + "/dev";
    std::error_code ec;
    std::filesystem::create_directories(a.cfg.sysfs_root, ec);
    if (!ec) return 0;
    std::fprintf(stderr, "gyro-fake-iio: %s: %s\n", a.cfg.sysfs_root.c_str(), ec.message().c_str());
    return 1;
}

// The accel channels on a device of their own, as split IMU drivers have them.
gyrod::FakeIioConfig accel_device_config(Args& a) {
    gyrod::FakeIioConfig accel_cfg = a.cfg;
    accel_cfg.number = 1;
    accel_cfg.name = a.accel_device;
    accel_cfg.label.clear();
    accel_cfg.with_gyro = false;
    accel_cfg.deliver_at_watermark = false;  // gyrod drains it without blocking
    accel_cfg.delivery_delay_s = a.accel_delay_ms * 1e-3;
    accel_cfg.with_temp = false;
    accel_cfg.trigger_name.clear();
    accel_cfg.mount_attr = a.cfg.mount_attr.empty() ? "" : "in_accel_mount_matrix";
    a.cfg.with_accel = false;
    return accel_cfg;
}

pid_t run_command(std::vector<std::string>& command) {
    const pid_t child = ::fork();
    if (child == 0) {
        std::vector<char*> args;
        for (auto& word : command) args.push_back(word.data());
        args.push_back(nullptr);
        ::execvp(args[0], args.data());
        std::fprintf(stderr, "gyro-fake-iio: %s: %s\n", args[0], std::strerror(errno));
        std::_Exit(127);
    }
    return child;
}

// One control line: what a test does to the device.
void control(const std::string& cmd, gyrod::FakeIioDevice& dev, gyrod::FakeIioDevice* accel, pid_t child) {
    gyrod::Status st = gyrod::Ok{};
    if (cmd == "stall")
        dev.stall(true);
    else if (cmd == "resume")
        dev.stall(false);
    else if (cmd == "remove")
        st = dev.remove();
    else if (cmd == "restore")
        st = dev.restore();
    else if (cmd == "restore-unbuffered")
        st = dev.restore(false);
    else if (cmd == "stall-accel" && accel)
        accel->stall(true);
    else if (cmd == "resume-accel" && accel)
        accel->stall(false);
    else if (cmd == "quit")
        ::kill(child, SIGTERM);
    else if (!cmd.empty())
        std::fprintf(stderr,
                     "gyro-fake-iio: unknown control '%s' (stall, resume, remove, restore, restore-unbuffered, "
                     "stall-accel, resume-accel, quit)\n",
                     cmd.c_str());
    if (!st.ok())
        std::fprintf(stderr, "gyro-fake-iio: %s: %s\n", cmd.c_str(), st.error().message.c_str());
    else if (!cmd.empty())
        std::fprintf(stderr, "gyro-fake-iio: %s done (%llu scans written, %llu dropped)\n", cmd.c_str(),
                     (unsigned long long)dev.scans_written(), (unsigned long long)dev.scans_dropped());
}

// Control lines until the command ends (or a signal ends it); its exit status.
int serve_until_done(const std::string& control_path, gyrod::FakeIioDevice& dev, gyrod::FakeIioDevice* accel,
                     pid_t child) {
    int in = control_path.empty() ? STDIN_FILENO : ::open(control_path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (in < 0) {
        std::fprintf(stderr, "gyro-fake-iio: %s: %s\n", control_path.c_str(), std::strerror(errno));
        ::kill(child, SIGTERM);
    }
    std::string pending;
    int status = 0;
    for (;;) {
        if (::waitpid(child, &status, WNOHANG) == child) break;
        if (g_signal) {
            ::kill(child, SIGTERM);
            ::waitpid(child, &status, 0);
            break;
        }
        if (in < 0) {  // no control input (closed, or at its end): just wait for the command
            ::poll(nullptr, 0, 50);
            continue;
        }
        pollfd p{in, POLLIN, 0};
        if (::poll(&p, 1, 50) <= 0) continue;
        char buf[256];
        const ssize_t n = ::read(in, buf, sizeof buf);
        if (n == 0 && in == STDIN_FILENO) in = -1;  // stdin at its end would poll readable forever
        if (n <= 0) continue;
        pending.append(buf, size_t(n));
        for (size_t nl; (nl = pending.find('\n')) != std::string::npos; pending.erase(0, nl + 1))
            control(pending.substr(0, nl), dev, accel, child);
    }
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

int fail(const gyrod::Error& e) {
    std::fprintf(stderr, "gyro-fake-iio: %s\n", e.message.c_str());
    return 1;
}
}  // namespace

int main(int argc, char** argv) {
    gyrod::cli::App app{"gyro-fake-iio - a fake IIO gyro (sim: data, any scan layout) in a private mount namespace"};
    app.set_version_flag("--version", std::string("gyro-fake-iio ") + GYROD_VERSION_FULL);
    Args a;
    add_args(app, a);
    if (const gyrod::cli::Parsed parsed = app.parse(argc, argv); parsed.stop) return parsed.exit_code;
    if (const int code = finish_config(a); code != 0) return code;
    if (const int code = enter_root(a); code != 0) return code;
    std::unique_ptr<gyrod::FakeIioDevice> accel;
    if (!a.accel_device.empty()) accel = std::make_unique<gyrod::FakeIioDevice>(accel_device_config(a));
    gyrod::FakeIioDevice dev(a.cfg);
    if (auto st = dev.create(); !st.ok()) return fail(st.error());
    if (accel) {
        if (auto st = accel->create(); !st.ok()) return fail(st.error());
        std::fprintf(stderr, "gyro-fake-iio: %s (%s) has the accel channels\n", accel->device_dir().c_str(),
                     a.accel_device.c_str());
    }
    std::fprintf(stderr, "gyro-fake-iio: %s (%s, %s) streaming %s\n", dev.device_dir().c_str(), a.cfg.name.c_str(),
                 a.gyro_type.c_str(), a.cfg.sim_uri.c_str());
    if (a.absent) {
        if (auto st = dev.remove(); !st.ok()) return fail(st.error());
        std::fprintf(stderr, "gyro-fake-iio: the gyro is absent until 'restore'\n");
    }
    const pid_t child = run_command(a.command);
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    ::sigaction(SIGTERM, &sa, nullptr);
    ::sigaction(SIGINT, &sa, nullptr);
    return serve_until_done(a.control, dev, accel.get(), child);
}
