#include "drivers/fake_iio.h"

#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <time.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <vector>

#include "drivers/source.h"
#include "model/base/clock.h"

namespace gyrod {

namespace fs = std::filesystem;

namespace {
Status sys_error(const std::string& what) { return make_error(errno, what + ": " + std::strerror(errno)); }

bool write_text(const std::string& path, const std::string& text) {
    std::ofstream f(path, std::ios::trunc);
    f << text << "\n";
    return bool(f);
}

std::string slurp(const std::string& path) {
    std::ifstream f(path);
    if (!f) return {};
    std::string s((std::istreambuf_iterator<char>(f)), {});
    // As sysfs would: libiio writes "1" with its terminating NUL.
    s = s.substr(0, s.find('\0'));
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
    return s;
}

}  // namespace

// Scan channels of the fake, bmi160-like: accel 0..2, anglvel 3..5, temp 6, timestamp 7.
// (Named, not anonymous: FakeIioDevice::StreamState holds them.)
namespace fake_iio_detail {
struct Chan {
    std::string file;  // scan_elements prefix, e.g. "in_anglvel_x"
    int index;
    ScanType type;
    int kind;  // 0 gyro, 1 accel, 2 temp, 3 timestamp
    int axis;
};

std::vector<Chan> channels_of(const FakeIioConfig& c) {
    std::vector<Chan> v;
    const char* xyz[] = {"x", "y", "z"};
    if (c.with_accel)
        for (int a = 0; a < 3; ++a) v.push_back({std::string("in_accel_") + xyz[a], a, c.accel_type, 1, a});
    if (c.with_gyro)
        for (int a = 0; a < 3; ++a) v.push_back({std::string("in_anglvel_") + xyz[a], 3 + a, c.gyro_type, 0, a});
    if (c.with_temp) v.push_back({"in_temp", 6, c.temp_type, 2, 0});
    if (c.with_timestamp) {
        ScanType ts;
        ts.is_signed = true;
        ts.bits = ts.storage_bits = 64;
        v.push_back({"in_timestamp", 7, ts, 3, 0});
    }
    return v;
}
}  // namespace fake_iio_detail
using fake_iio_detail::Chan;
using fake_iio_detail::channels_of;

namespace {
constexpr double kTempScale = 1.953125;  // milli degC per LSB
constexpr double kTempOffset = 11776;    // LSB: raw 0 is 23 degC
}  // namespace

Status FakeIioDevice::enter_private_namespace() {
    if (::unshare(CLONE_NEWNS) != 0)
        return make_error(errno, std::string("unshare(CLONE_NEWNS): ") + std::strerror(errno) +
                                     " (a private mount namespace needs root or CAP_SYS_ADMIN)");
    if (::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0) return sys_error("making / private");
    if (::mount("tmpfs", "/sys/bus", "tmpfs", MS_NOSUID | MS_NOEXEC, "mode=0755") != 0)
        return sys_error("tmpfs on /sys/bus");
    if (::mount("tmpfs", "/dev", "tmpfs", MS_NOSUID | MS_NOEXEC, "mode=0755") != 0) return sys_error("tmpfs on /dev");
    struct Node {
        const char* path;
        unsigned major, minor;
    };
    const Node nodes[] = {{"/dev/null", 1, 3},   {"/dev/zero", 1, 5},    {"/dev/full", 1, 7},
                          {"/dev/random", 1, 8}, {"/dev/urandom", 1, 9}, {"/dev/tty", 5, 0}};
    for (const Node& n : nodes) {
        if (::mknod(n.path, S_IFCHR | 0666, makedev(n.major, n.minor)) != 0)
            return sys_error(std::string("mknod ") + n.path);
        ::chmod(n.path, 0666);
    }
    (void)!::symlink("/proc/self/fd", "/dev/fd");
    std::error_code ec;
    fs::create_directories("/sys/bus/iio/devices", ec);
    if (ec) return make_error(ec.value(), "/sys/bus/iio/devices: " + ec.message());
    return Ok{};
}

FakeIioDevice::FakeIioDevice(FakeIioConfig config) : cfg_(std::move(config)) {}

FakeIioDevice::~FakeIioDevice() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    std::lock_guard<std::mutex> lock(mu_);
    if (fifo_fd_ >= 0) ::close(fifo_fd_);
}

std::string FakeIioDevice::device_dir() const { return cfg_.sysfs_root + "/iio:device" + std::to_string(cfg_.number); }
// With a parent, the device lives under it and devices/iio:deviceN links
// there, as in the kernel's sysfs (/sys/bus/iio/devices/iio:device0 ->
// ../../../devices/.../i2c-1/1-0068/iio:device0).
std::string FakeIioDevice::real_dir() const {
    if (cfg_.parent.empty()) return device_dir();
    return cfg_.sysfs_root + "/../.fake-devices/" + cfg_.parent + "/iio:device" + std::to_string(cfg_.number);
}

std::string FakeIioDevice::node_path() const { return cfg_.dev_root + "/iio:device" + std::to_string(cfg_.number); }

std::string FakeIioDevice::read_attr(const std::string& rel) const { return slurp(device_dir() + "/" + rel); }

// The channels' _raw, _scale, _offset and mount matrix attributes.
bool FakeIioDevice::write_channel_attributes(const std::string& d) const {
    bool ok = true;
    char num[64];
    std::snprintf(num, sizeof num, "%.9g", cfg_.gyro_scale);
    const std::string gyro = cfg_.gyro_scale_text.empty() ? std::string(num) : cfg_.gyro_scale_text;
    for (const char* a : {"x", "y", "z"}) {
        if (cfg_.with_gyro) ok &= write_text(d + "/in_anglvel_" + a + "_raw", "0");
        if (cfg_.with_gyro && cfg_.per_axis_scale) ok &= write_text(d + "/in_anglvel_" + a + "_scale", gyro);
        if (cfg_.with_accel) ok &= write_text(d + "/in_accel_" + a + "_raw", "0");
    }
    if (cfg_.with_gyro && !cfg_.per_axis_scale) ok &= write_text(d + "/in_anglvel_scale", gyro);
    if (cfg_.with_gyro && cfg_.gyro_offset != 0)
        ok &= write_text(d + "/in_anglvel_offset", std::to_string(cfg_.gyro_offset));
    if (cfg_.with_accel) {
        std::snprintf(num, sizeof num, "%.9g", cfg_.accel_scale);
        ok &= write_text(d + "/in_accel_scale", num);
    }
    if (cfg_.with_temp) {
        ok &= write_text(d + "/in_temp_raw", "0");
        std::snprintf(num, sizeof num, "%.9g", kTempScale);
        ok &= write_text(d + "/in_temp_scale", num);
        std::snprintf(num, sizeof num, "%.9g", kTempOffset);
        ok &= write_text(d + "/in_temp_offset", num);
    }
    if (!cfg_.mount_attr.empty()) ok &= write_text(d + "/" + cfg_.mount_attr, format_mount_matrix(cfg_.mount));
    return ok;
}

Status FakeIioDevice::build_tree() {
    // Built aside and renamed into place, as the kernel shows a device only
    // once its attribute groups exist; a reader never sees half a device.
    const std::string final_dir = real_dir();
    const std::string d = cfg_.sysfs_root + "/../.fake-iio-staging-" + std::to_string(cfg_.number);
    std::error_code ec;
    fs::remove_all(d, ec);
    fs::remove_all(final_dir, ec);
    fs::remove(device_dir(), ec);
    fs::create_directories(d + "/buffer", ec);
    if (cfg_.buffered) fs::create_directories(d + "/scan_elements", ec);
    fs::create_directories(d + "/trigger", ec);
    if (ec) return make_error(ec.value(), d + ": " + ec.message());
    bool ok = write_text(d + "/name", cfg_.name);
    if (!cfg_.label.empty()) ok &= write_text(d + "/label", cfg_.label);
    ok &= write_channel_attributes(d);
    char num[64];
    // The device's rate comes from its sim: URI.
    double rate = 200;
    if (auto src = make_source(cfg_.sim_uri); src.ok()) rate = (*src)->rate_hz();
    std::snprintf(num, sizeof num, "%g", rate);
    ok &= write_text(d + "/sampling_frequency", num);
    ok &= write_text(d + "/sampling_frequency_available", cfg_.rates_available.empty() ? num : cfg_.rates_available);
    if (cfg_.timestamp_clock_writable) ok &= write_text(d + "/current_timestamp_clock", "realtime");
    ok &= write_text(d + "/buffer/enable", "0");
    ok &= write_text(d + "/buffer/length", "0");
    ok &= write_text(d + "/buffer/watermark", "1");  // the kernel's default; libiio sets it to the buffer's size
    ok &= write_text(d + "/trigger/current_trigger", "");
    if (cfg_.buffered)
        for (const Chan& c : channels_of(cfg_)) {
            const std::string p = d + "/scan_elements/" + c.file;
            ok &= write_text(p + "_en", "0");
            ok &= write_text(p + "_index", std::to_string(c.index));
            ok &= write_text(p + "_type", format_scan_type(c.type));
        }
    if (!cfg_.trigger_name.empty()) {
        const std::string t = cfg_.sysfs_root + "/trigger" + std::to_string(cfg_.number);
        fs::create_directories(t, ec);
        ok &= write_text(t + "/name", cfg_.trigger_name);
    }
    if (!ok) return make_error(EIO, d + ": could not write the fake sysfs tree");
    if (cfg_.buffered) {
        const std::string node = node_path();
        ::unlink(node.c_str());
        if (::mkfifo(node.c_str(), 0660) != 0) return sys_error("mkfifo " + node);
        // Read-write, so opening never blocks and the pipe lives while the device does.
        const int fd = ::open(node.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
        if (fd < 0) return sys_error("open " + node);
        fifo_fd_ = fd;
    }
    if (!cfg_.parent.empty()) fs::create_directories(fs::path(final_dir).parent_path(), ec);
    fs::rename(d, final_dir, ec);
    if (ec) return make_error(ec.value(), "rename " + d + " to " + final_dir + ": " + ec.message());
    if (!cfg_.parent.empty()) {
        fs::create_symlink("../.fake-devices/" + cfg_.parent + "/iio:device" + std::to_string(cfg_.number),
                           device_dir(), ec);
        if (ec) return make_error(ec.value(), "symlink " + device_dir() + ": " + ec.message());
    }
    present_ = true;
    return Ok{};
}

Status FakeIioDevice::create() {
    auto src = make_source(cfg_.sim_uri);
    if (!src.ok()) return src.error();
    {
        std::lock_guard<std::mutex> lock(mu_);
        if (auto st = build_tree(); !st.ok()) return st;
    }
    thread_ = std::thread([this] { stream(); });
    return Ok{};
}

void FakeIioDevice::stall(bool stalled) { stalled_ = stalled; }

Status FakeIioDevice::remove() {
    std::lock_guard<std::mutex> lock(mu_);
    present_ = false;
    if (fifo_fd_ >= 0) ::close(fifo_fd_);  // the reader's poll sees the hang-up
    fifo_fd_ = -1;
    ::unlink(node_path().c_str());
    // Gone at once (renamed away, then deleted), as a kernel device is.
    const std::string gone = cfg_.sysfs_root + "/../.fake-iio-removed-" + std::to_string(cfg_.number);
    std::error_code ec;
    fs::remove_all(gone, ec);
    if (!cfg_.parent.empty()) fs::remove(device_dir(), ec);
    fs::rename(real_dir(), gone, ec);
    if (ec) return make_error(ec.value(), device_dir() + ": " + ec.message());
    fs::remove_all(gone, ec);
    return Ok{};
}

Status FakeIioDevice::restore(bool buffered) {
    std::lock_guard<std::mutex> lock(mu_);
    cfg_.buffered = buffered;
    return build_tree();
}

// What the streaming thread knows of the reader's configuration.
struct FakeIioDevice::StreamState {
    std::vector<Chan> all, enabled;
    ScanLayout layout;
    bool enabled_state = false, realtime = true;
    int64_t next_check_ns = 0;
    std::vector<uint8_t> pending;         // encoded scans not yet written: fewer than the watermark, or not due
    std::vector<int64_t> pending_due_ns;  // when each pending scan may go (delivery_delay_s)
    long watermark = 1;
    Mat3 to_sensor;  // the sensor sees the body rate rotated back
};

void FakeIioDevice::stream() {
    auto made = make_source(cfg_.sim_uri);
    if (!made.ok()) return;
    std::unique_ptr<Source> src = std::move(*made);
    if (!src->open().ok()) return;
    StreamState st;
    st.all = channels_of(cfg_);
    st.to_sensor = cfg_.mount.transpose();
    std::array<Sample, 64> batch{};
    while (!stop_) {
        pollfd p{src->fd(), POLLIN, 0};
        if (::poll(&p, 1, 20) <= 0) continue;
        auto n = src->read(batch);
        if (!n.ok() || *n == 0) continue;
        std::lock_guard<std::mutex> lock(mu_);
        follow_reader(st, monotonic_ns());
        const std::span<const Sample> samples(batch.data(), *n);
        if (present_ && !cfg_.buffered && !stalled_) {
            write_raw(st, samples.back());
            scans_written_ += *n;
            continue;
        }
        if (!present_ || !st.enabled_state || stalled_ || fifo_fd_ < 0 || st.layout.scan_bytes == 0) {
            scans_dropped_ += *n;
            continue;
        }
        encode(st, samples);
        deliver(st);
    }
}

// What the reader configured, as a driver would see it, checked every 10 ms.
void FakeIioDevice::follow_reader(StreamState& st, int64_t now) {
    if (!present_ || now < st.next_check_ns) return;
    st.next_check_ns = now + 10'000'000;
    const bool en = slurp(device_dir() + "/buffer/enable") == "1";
    if (en && !st.enabled_state) {
        st.enabled.clear();
        std::vector<ScanType> types;
        for (const Chan& c : st.all)
            if (slurp(device_dir() + "/scan_elements/" + c.file + "_en") == "1") {
                st.enabled.push_back(c);
                types.push_back(c.type);
            }
        st.layout = compute_scan_layout(types);
        st.realtime = slurp(device_dir() + "/current_timestamp_clock") != "monotonic";
        st.watermark = std::max(1L, std::atol(slurp(device_dir() + "/buffer/watermark").c_str()));
        st.pending.clear();
        st.pending_due_ns.clear();
    }
    if (!en && st.enabled_state && fifo_fd_ >= 0) {  // disabled: what was queued is gone
        uint8_t junk[4096];
        while (::read(fifo_fd_, junk, sizeof junk) > 0) {}
    }
    st.enabled_state = en;
}

// No buffer: the latest values sit in _raw.
void FakeIioDevice::write_raw(const StreamState& st, const Sample& last) {
    const Vec3 g = st.to_sensor * last.gyro_rad_s;
    const char* xyz[] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a)
        write_text(device_dir() + "/in_anglvel_" + xyz[a] + "_raw",
                   std::to_string(std::llround(g[a] / cfg_.gyro_scale - cfg_.gyro_offset)));
}

void FakeIioDevice::encode(StreamState& st, std::span<const Sample> samples) {
    const int64_t mono_to_rt = clock_ns(CLOCK_REALTIME) - clock_ns(CLOCK_MONOTONIC);
    const int64_t due = monotonic_ns() + s_to_ns(cfg_.delivery_delay_s);
    st.pending_due_ns.insert(st.pending_due_ns.end(), samples.size(), due);
    const size_t first = st.pending.size();
    st.pending.resize(first + samples.size() * st.layout.scan_bytes, 0);
    for (size_t i = 0; i < samples.size(); ++i) {
        const Sample& s = samples[i];
        uint8_t* scan = st.pending.data() + first + i * st.layout.scan_bytes;
        const Vec3 g = st.to_sensor * s.gyro_rad_s;
        const Vec3 acc = st.to_sensor * s.accel_m_s2;
        for (size_t c = 0; c < st.enabled.size(); ++c) {
            const Chan& ch = st.enabled[c];
            int64_t v = 0;
            switch (ch.kind) {
                case 0: v = std::llround(g[ch.axis] / cfg_.gyro_scale - cfg_.gyro_offset); break;
                case 1: v = std::llround(acc[ch.axis] / cfg_.accel_scale); break;
                case 2: v = std::llround(s.temp_c * 1000.0 / kTempScale - kTempOffset); break;
                default: v = s.t_ns + (st.realtime ? mono_to_rt : 0); break;
            }
            for (unsigned k = 0; k < ch.type.repeat; ++k)
                encode_scan_element(scan + st.layout.offsets[c], ch.type, v, k);
        }
    }
}

// As the kernel's poll does, the reader wakes when `watermark` scans wait:
// they are written together, whole scans per write, each write <= PIPE_BUF
// so it is atomic and the reader never sees a torn scan.
void FakeIioDevice::deliver(StreamState& st) {
    if (cfg_.deliver_at_watermark && st.pending.size() < size_t(st.watermark) * st.layout.scan_bytes) return;
    // Only the scans that are due: a delivery delay holds the rest back.
    const int64_t now = monotonic_ns();
    size_t due = 0;
    while (due < st.pending_due_ns.size() && st.pending_due_ns[due] <= now) ++due;
    const size_t bytes = due * st.layout.scan_bytes;
    const size_t per_write = std::max<size_t>(1, 4096 / st.layout.scan_bytes) * st.layout.scan_bytes;
    for (size_t off = 0; off < bytes; off += per_write) {
        const size_t len = std::min(per_write, bytes - off);
        const ssize_t w = ::write(fifo_fd_, st.pending.data() + off, len);
        if (w == ssize_t(len))
            scans_written_ += len / st.layout.scan_bytes;
        else
            scans_dropped_ += len / st.layout.scan_bytes;  // pipe full: the reader is behind (an overrun)
    }
    st.pending.erase(st.pending.begin(), st.pending.begin() + long(bytes));
    st.pending_due_ns.erase(st.pending_due_ns.begin(), st.pending_due_ns.begin() + long(due));
}

}  // namespace gyrod
