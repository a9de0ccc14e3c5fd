#include "drivers/iio_source.h"
#include "drivers/mounted_source.h"

#include <dirent.h>
#include <iio.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>

#include "model/base/clock.h"

namespace gyrod {

Result<IioOptions> iio_options_from_uri(SourceUri& uri) {
    IioOptions o;
    const std::string& path = uri.path();
    const size_t at = path.find('@');
    o.device = path.substr(0, at);
    if (at != std::string::npos) {
        o.context_uri = path.substr(at + 1);
        if (o.context_uri.empty()) return uri.error("empty context after '@'");
    }
    auto mount = take_mount(uri);
    if (!mount.ok()) return mount.error();
    double buffer_ms = o.buffer_s * 1e3, timeout_ms = o.refill_timeout_s * 1e3;
    uri.take("rate", o.rate_hz, 0, 100000);
    uri.take("trigger", o.trigger);
    uri.take("accel", o.accel_device);
    uri.take("buffer_ms", buffer_ms, 0.1, 1000);
    uri.take("timeout_ms", timeout_ms, 10, 60000);
    uri.take("poll_hz", o.poll_hz, 1, 1000);
    if (auto st = uri.finish(); !st.ok()) return st.error();
    o.buffer_s = buffer_ms * 1e-3;
    o.refill_timeout_s = timeout_ms * 1e-3;
    if (*mount) {
        o.has_mount_override = true;
        o.mount_override = **mount;
    }
    return o;
}

namespace {
// Until the device is found: what the URI names.
std::string iio_device_id(const std::string& device, const std::string& context_uri) {
    return "iio-" + (device.empty() ? std::string("auto") : device) + (context_uri.empty() ? "" : "@" + context_uri);
}

// Once found: what identifies the hardware across boots, replugs and
// iio:deviceN renumbering. Its label if it has one (a device-tree label names
// the chip's place on the board); else its name and its parent's bus address
// (two chips of one model on a board differ there); else its name.
std::string stable_iio_id(const iio_device* dev, const std::string& context_uri) {
    const std::string ctx = context_uri.empty() ? "" : "@" + context_uri;
    if (const char* label = iio_device_get_label(dev); label && *label) return "iio-" + std::string(label) + ctx;
    const char* name = iio_device_get_name(dev);
    const std::string base = "iio-" + std::string(name ? name : iio_device_get_id(dev));
    const std::string bus = context_uri.empty() ? iio::parent_bus_address(dev) : "";
    return base + (bus.empty() ? "" : "-" + bus) + ctx;
}

IioAccelOptions accel_options(const IioOptions& o) {
    return {o.accel_device, o.accel_stale_s, o.buffer_s, o.has_mount_override, o.mount_override};
}
}  // namespace

IioSource::IioSource(IioOptions options, std::string uri)
    : opt_(std::move(options)),
      uri_(std::move(uri)),
      device_id_(iio_device_id(opt_.device, opt_.context_uri)),
      log_("iio", device_id_),
      accel_dev_(accel_options(opt_), log_),
      ring_(8192),
      health_(log_) {}

IioSource::~IioSource() {
    {
        std::lock_guard<std::mutex> lock(mu_);
        stop_ = true;
        reader_.cancel();  // unblocks a pending refill
    }
    stop_cv_.notify_all();
    if (thread_.joinable()) thread_.join();
    disconnect();
}

// Connecting is the reader thread's job, the first time too: a network
// context can take seconds to answer, and the event loop must not wait.
Status IioSource::open() {
    if (thread_.joinable()) return Ok{};
    wake_fd_.reset(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
    if (!wake_fd_.valid()) return errno_error("iio: eventfd", errno);
    health_.waiting("connecting");
    thread_ = std::thread([this] { run(); });
    return Ok{};
}

std::string IioSource::device_id() const {
    std::lock_guard<std::mutex> lock(mu_);
    return device_id_;
}

std::vector<std::string> IioSource::legacy_ids() const {
    std::lock_guard<std::mutex> lock(mu_);
    std::vector<std::string> out;
    for (const auto& id : legacy_ids_)
        if (id != device_id_ && std::find(out.begin(), out.end(), id) == out.end()) out.push_back(id);
    return out;
}

Status IioSource::connect() {
    auto ctx = iio::open_context(opt_.context_uri, opt_.refill_timeout_s);
    if (!ctx.ok()) return ctx.error();
    ctx_ = *ctx;
    if (auto st = find_device(); !st.ok()) return st;
    if (auto st = find_channels(); !st.ok()) return st;
    if (auto st = read_calibration(); !st.ok()) return st;
    if (auto st = apply_rate(); !st.ok()) return st;
    if (!buffered_) {
        log_.warn("no buffer support; polling _raw attributes at %g Hz (timing is approximate)", rate_hz());
        if (!opt_.accel_device.empty())
            log_.warn("accel=%s is read only beside a buffered gyro; no accel", opt_.accel_device.c_str());
        polled_.set_channels(gyro_, has_accel_ ? accel_ : nullptr, has_temp_ ? &temp_ : nullptr);
        return Ok{};
    }
    if (auto st = start_buffer(); !st.ok()) return st;
    if (opt_.accel_device.empty()) return Ok{};
    if (auto st = accel_dev_.connect(ctx_, rate_hz()); !st.ok()) return st;
    mount_accel_ = accel_dev_.mount();
    return Ok{};
}

Status IioSource::find_device() {
    const std::string where = opt_.context_uri.empty() ? "local context" : "context " + opt_.context_uri;
    dev_ = opt_.device.empty() ? iio::find_first_gyro(ctx_) : iio::find_device(ctx_, opt_.device);
    if (!dev_)
        return make_error(ENODEV, "iio: " +
                                      (opt_.device.empty() ? std::string("no device with anglvel channels")
                                                           : "no device named '" + opt_.device + "'") +
                                      " in the " + where + "; " + iio::describe_devices(ctx_));
    dev_name_ = iio::display_name(dev_);
    if (!iio::has_gyro_channels(dev_)) return make_error(ENODEV, "iio: " + dev_name_ + " has no anglvel channels");
    return Ok{};
}

// Gyro x/y/z (required), accel and temperature where the device has them.
Status IioSource::find_channels() {
    if (!iio::find_xyz(dev_, IIO_ANGL_VEL, gyro_))
        for (int a = 0; a < 3; ++a)
            if (!gyro_[a].ch)
                return make_error(ENODEV, "iio: " + dev_name_ + ": anglvel axis " + "xyz"[a] + " missing");
    buffered_ =
        iio::is_scan_element(gyro_[0].ch) && iio::is_scan_element(gyro_[1].ch) && iio::is_scan_element(gyro_[2].ch);
    // A device that had a buffer and comes back without one is still appearing
    // (its sysfs groups are not all there); polling its _raw files now would
    // serve whatever they hold. Try again later.
    if (opened_buffered_ && !buffered_)
        return make_error(EAGAIN, "iio: " + dev_name_ + " is back without its buffer (still appearing?)");
    auto usable = [this](const iio_channel* ch) { return ch && (!buffered_ || iio::is_scan_element(ch)); };
    // accel=: the other device's accel, not this one's.
    has_accel_ = opt_.accel_device.empty() && iio::find_xyz(dev_, IIO_ACCEL, accel_) && usable(accel_[0].ch) &&
                 usable(accel_[1].ch) && usable(accel_[2].ch);
    temp_ = {};
    temp_.ch = iio::find_channel(dev_, IIO_TEMP, IIO_NO_MOD);
    has_temp_ = usable(temp_.ch);
    ts_ = {};
    ts_.ch = buffered_ ? iio::find_channel(dev_, IIO_TIMESTAMP, IIO_NO_MOD) : nullptr;
    if (!iio::is_scan_element(ts_.ch)) ts_.ch = nullptr;
    return Ok{};
}

// Scale, offset and mount matrix: read at every connect (libiio caches
// format.scale from the first scan, and a reprobed driver may differ).
Status IioSource::read_calibration() {
    for (int a = 0; a < 3; ++a) {
        const char axis[2] = {"xyz"[a], 0};
        if (auto st = iio::read_conversion(dev_, dev_name_, gyro_[a], "anglvel", axis, buffered_); !st.ok()) return st;
        if (has_accel_)
            if (auto st = iio::read_conversion(dev_, dev_name_, accel_[a], "accel", axis, buffered_); !st.ok())
                return st;
    }
    if (has_temp_)
        if (auto st = iio::read_conversion(dev_, dev_name_, temp_, "temp", nullptr, buffered_); !st.ok()) return st;
    if (auto st = iio::read_mount(dev_, dev_name_, {"in_anglvel_mount_matrix", "mount_matrix"}, mount_gyro_); !st.ok())
        return st;
    if (auto st = iio::read_mount(dev_, dev_name_, {"in_accel_mount_matrix", "mount_matrix"}, mount_accel_); !st.ok())
        return st;
    if (opt_.has_mount_override) mount_gyro_ = mount_accel_ = opt_.mount_override;
    return Ok{};
}

Status IioSource::apply_rate() {
    auto applied = iio::apply_rate(dev_, dev_name_, opt_.rate_hz, log_);
    if (!applied.ok()) return applied.error();
    double rate = *applied;
    if (rate <= 0) {
        rate = opt_.rate_hz > 0 ? opt_.rate_hz : 100.0;
        log_.warn("no sampling_frequency attribute; assuming %g Hz", rate);
    }
    if (!buffered_) rate = std::min(rate, opt_.poll_hz);  // polled: as fast as we poll, no faster
    rate_hz_.store(rate, std::memory_order_relaxed);
    iio::select_timestamp_clock(dev_, log_, ts_);
    return Ok{};
}

// The trigger, the scan channels we use (only those) and a blocking buffer.
Status IioSource::start_buffer() {
    if (!opt_.trigger.empty()) {
        const iio_device* trig = iio_context_find_device(ctx_, opt_.trigger.c_str());
        if (!trig || !iio_device_is_trigger(trig))
            return make_error(ENODEV, "iio: no trigger named '" + opt_.trigger + "'; " + iio::describe_devices(ctx_));
        if (int r = iio_device_set_trigger(dev_, trig); r < 0)
            return make_error(
                -r, "iio: " + dev_name_ + ": cannot attach trigger " + opt_.trigger + ": " + iio::errno_text(r));
    }
    std::vector<iio::Channel*> wanted = {&gyro_[0], &gyro_[1], &gyro_[2]};
    if (has_accel_) wanted.insert(wanted.end(), {&accel_[0], &accel_[1], &accel_[2]});
    if (has_temp_) wanted.push_back(&temp_);
    auto bytes = iio::enable_and_place(dev_, dev_name_, wanted, &ts_);
    if (!bytes.ok()) return bytes.error();
    // One refill covers at most buffer_s: latency matters more than syscalls.
    const size_t samples = size_t(std::max(1.0, std::floor(rate_hz() * opt_.buffer_s)));
    std::lock_guard<std::mutex> lock(mu_);  // the destructor may cancel it
    return reader_.open(dev_, dev_name_, *bytes, ts_, rate_hz(), samples, true, log_, opt_.trigger.empty());
}

void IioSource::disconnect() {
    {
        std::lock_guard<std::mutex> lock(mu_);
        reader_.close();
    }
    accel_dev_.disconnect();
    if (ctx_) iio_context_destroy(ctx_);
    ctx_ = nullptr;
    dev_ = nullptr;
}

bool IioSource::sleep_for(double seconds) {
    std::unique_lock<std::mutex> lock(mu_);
    return !stop_cv_.wait_for(lock, std::chrono::duration<double>(seconds), [this] { return stop_.load(); });
}

namespace {
// The names in the local IIO bus: a change means a device appeared or went.
std::string local_iio_listing() {
    std::string names;
    if (DIR* d = ::opendir("/sys/bus/iio/devices")) {
        while (const dirent* e = ::readdir(d)) {
            names += e->d_name;
            names += '/';
        }
        ::closedir(d);
    }
    return names;
}
}  // namespace

bool IioSource::wait_to_retry(Backoff& backoff) {
    const double wait_s = backoff.next_s();
    const bool local = opt_.context_uri.empty() || opt_.context_uri.rfind("local:", 0) == 0;
    if (!local) return sleep_for(wait_s);
    const std::string before = local_iio_listing();
    const int64_t until = monotonic_ns() + int64_t(wait_s * 1e9);
    for (int64_t now = monotonic_ns(); now < until; now = monotonic_ns()) {
        if (!sleep_for(std::min(opt_.presence_check_s, double(until - now) * 1e-9))) return false;
        if (local_iio_listing() != before) {
            backoff.reset();  // it may still be probing: the next tries come quickly
            return true;
        }
    }
    return true;
}

// One attempt; on failure, the wait before the next. False if stopping.
bool IioSource::try_connect(Backoff& backoff) {
    if (auto st = connect(); !st.ok()) {
        disconnect();
        health_.fault(st.error().message);
        return wait_to_retry(backoff);
    }
    backoff.reset();
    if (!ever_connected_) {
        on_first_connect();
        return true;
    }
    char how[160];
    std::snprintf(how, sizeof how, "device is back (%s at %g Hz)", dev_name_.c_str(), rate_hz());
    health_.connected(how);
    after_outage_ = true;
    time_guard_.reset();  // a re-probed device may stamp from a new base
    generation_.fetch_add(1, std::memory_order_release);
    return true;
}

void IioSource::on_first_connect() {
    ever_connected_ = true;
    opened_buffered_ = buffered_;
    legacy_ids_ = {iio_device_id(opt_.device.empty() ? dev_name_ : opt_.device, opt_.context_uri),
                   iio_device_id(dev_name_, opt_.context_uri)};
    // Found by its channels: keep the name, so a reconnect finds the same device.
    if (opt_.device.empty()) opt_.device = dev_name_;
    {
        std::lock_guard<std::mutex> lock(mu_);
        device_id_ = stable_iio_id(dev_, opt_.context_uri);
        log_.set_subject(device_id_);
        health_.set_subject(device_id_);
    }
    log_.info("connected to %s at %g Hz", dev_name_.c_str(), rate_hz());
    health_.connected("");
}

void IioSource::run() {
    // Not found yet: 1 s growing to 30 s. Lost after working: back quickly.
    Backoff first(1.0, 30.0), again(opt_.retry_initial_s, opt_.retry_max_s);
    double stalled_s = 0;
    while (!stop_) {
        if (!ctx_) {
            if (!try_connect(ever_connected_ ? again : first)) break;
            stalled_s = 0;
            continue;
        }
        if (!buffered_) {
            poll_once();
            continue;
        }
        const ssize_t n = reader_.refill();
        if (stop_) break;
        if (n == -ETIMEDOUT || n == -EAGAIN) {
            stalled_s += opt_.refill_timeout_s;
            on_refill_timeout(stalled_s);
            continue;
        }
        if (n < 0) {
            health_.fault("read failed: " + iio::errno_text(n) + " (device removed?)");
            disconnect();
            continue;
        }
        if (stalled_) log_.notice("data flowing again after %.1f s", stalled_s);
        stalled_ = false;
        stalled_s = 0;
        accel_dev_.drain();
        read_scans(size_t(n));
        wake();
    }
}

void IioSource::on_refill_timeout(double stalled_s) {
    health_.count_stall();
    if (!stalled_) log_.warn("no data for %.1f s (stalled)", stalled_s);
    stalled_ = true;
    after_outage_ = true;
    // A removed device looks like a stall (the kernel's poll just stops
    // reporting data), so ask sysfs: gone, or re-probed with the buffer off?
    char en[16] = {0};
    const ssize_t r = iio_device_buffer_attr_read(dev_, "enable", en, sizeof en);
    if (r < 0 && (r == -ENOENT || r == -ENODEV)) {
        health_.fault("device removed (" + dev_name_ + " is gone from sysfs)");
        disconnect();
    } else if (r > 0 && en[0] == '0') {
        health_.fault("device was reset (its buffer is disabled); reopening");
        disconnect();
    } else if (stalled_s >= opt_.reopen_after_s) {  // a wedged driver or trigger: start over
        health_.fault("stalled for " + std::to_string(int(stalled_s)) + " s; reopening");
        disconnect();
    }
}

void IioSource::read_scans(size_t n_bytes) {
    const bool separate_accel = accel_dev_.connected();
    reader_.for_each_scan(n_bytes, monotonic_ns(), [&](const uint8_t* p, int64_t t_ns) {
        const Vec3 g(convert_channel(p, gyro_[0].conv), convert_channel(p, gyro_[1].conv),
                     convert_channel(p, gyro_[2].conv));
        Vec3 acc = Vec3::Zero();
        if (has_accel_)
            acc = Vec3(convert_channel(p, accel_[0].conv), convert_channel(p, accel_[1].conv),
                       convert_channel(p, accel_[2].conv));
        const double temp_c = has_temp_ ? convert_channel(p, temp_.conv) * 1e-3 : 0;  // IIO temperature is milli degC
        bool with_accel = has_accel_;
        int64_t accel_t_ns = 0;  // the scan's own
        if (separate_accel) with_accel = accel_dev_.at(t_ns, acc, accel_t_ns);
        emit(g, t_ns, with_accel, acc, accel_t_ns, has_temp_, temp_c);
    });
}

void IioSource::poll_once() {
    IioPolledSample s;
    if (!polled_.read(s)) {
        health_.fault("reading in_anglvel_*_raw failed (device removed?)");
        disconnect();
        return;
    }
    after_outage_ = true;  // polling jitter is not an overrun
    emit(s.gyro_sensor, monotonic_ns(), s.has_accel, s.accel_sensor, 0, s.has_temp, s.temp_c);
    wake();
    (void)sleep_for(1.0 / rate_hz());
}

void IioSource::emit(const Vec3& gyro_sensor, int64_t t_ns, bool has_accel, const Vec3& accel_sensor,
                     int64_t accel_t_ns, bool has_temp, double temp_c) {
    Sample s;
    const double period_ns = 1e9 / rate_hz();
    // The shared time policy: a timestamp back or jumping ahead (a clock
    // step, a driver bug) is dropped and counted; a new base after a few.
    const TimeGuard::Verdict verdict = time_guard_.check(t_ns, monotonic_ns());
    if (verdict == TimeGuard::Verdict::TimeError) {
        health_.count_time_error();
        return;
    }
    if (verdict == TimeGuard::Verdict::NewBase) {
        log_.notice("timestamps jumped by %.3f s: following the new time base", double(t_ns - last_t_ns_) * 1e-9);
        after_outage_ = true;  // no overrun counted across the jump
        last_t_ns_ = 0;
    }
    if (last_t_ns_ != 0) {
        const double dt = double(t_ns - last_t_ns_);
        if (dt > 1.5 * period_ns) {
            // Samples missing: the sequence jumps so the loop counts the gap; outside
            // an outage they were lost in the kernel buffer (an overrun).
            const auto missing = uint64_t(std::llround(dt / period_ns)) - 1;
            next_seq_ += missing;
            if (!after_outage_) health_.count_overruns(missing);
        }
    }
    after_outage_ = false;
    last_t_ns_ = t_ns;
    s.seq = next_seq_++;
    s.t_ns = t_ns;
    s.gyro_rad_s = mount_gyro_ * gyro_sensor;
    s.has_accel = has_accel;
    if (has_accel) {
        s.accel_m_s2 = mount_accel_ * accel_sensor;
        s.accel_t_ns = accel_t_ns;
        // Served only while current: the scan's own, or at most one accel period old.
        s.accel_current =
            accel_t_ns == 0 || (accel_dev_.rate_hz() > 0 && double(t_ns - accel_t_ns) <= 1e9 / accel_dev_.rate_hz());
        accel_samples_.fetch_add(1, std::memory_order_relaxed);
        accel_norm_m_s2_.store(s.accel_m_s2.norm(), std::memory_order_relaxed);
    }
    s.has_temp = has_temp;
    s.temp_c = temp_c;
    if (!ring_.push(s)) health_.count_overruns(1);  // the event loop fell behind by a whole ring
}

void IioSource::wake() {
    const uint64_t one = 1;
    (void)!::write(wake_fd_.get(), &one, sizeof one);
}

Result<size_t> IioSource::read(std::span<Sample> out) {
    uint64_t drained = 0;
    (void)!::read(wake_fd_.get(), &drained, sizeof drained);
    size_t n = 0;
    while (n < out.size() && ring_.pop(out[n])) ++n;
    if (!ring_.empty()) wake();  // more than fit: stay readable
    return n;
}

SourceHealth IioSource::health() const {
    SourceHealth h = health_.snapshot();
    h.extra.emplace_back("accel_samples", double(accel_samples_.load(std::memory_order_relaxed)));
    h.extra.emplace_back("accel_norm_m_s2", accel_norm_m_s2_.load(std::memory_order_relaxed));
    if (!opt_.accel_device.empty()) h.extra.emplace_back("accel_stale", accel_dev_.stale() ? 1.0 : 0.0);
    return h;
}

}  // namespace gyrod
