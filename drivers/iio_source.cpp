#include "drivers/iio_source.h"

#include <iio.h>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "drivers/clock.h"

namespace gyrod {

namespace {

std::string errno_text(long code) { return std::strerror(int(code < 0 ? -code : code)); }

// The text of a device attribute, or an error naming the file.
Result<std::string> read_attr(const iio_device* dev, const std::string& file) {
    char buf[512];
    const ssize_t n = iio_device_attr_read(dev, file.c_str(), buf, sizeof buf);
    if (n < 0) return make_error(int(-n), file + ": " + errno_text(n));
    std::string s(buf, strnlen(buf, sizeof buf));
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
    return s;
}

Result<double> read_number(const iio_device* dev, const std::string& file) {
    auto s = read_attr(dev, file);
    if (!s.ok()) return s.error();
    double v = 0;
    if (!parse_double(*s, v)) return make_error(EINVAL, file + ": cannot parse '" + *s + "' as a number");
    return v;
}

// The first of the files that exists; ENOENT if none does.
Result<std::pair<std::string, double>> first_number(const iio_device* dev, std::initializer_list<std::string> files) {
    for (const std::string& f : files) {
        auto v = read_number(dev, f);
        if (v.ok()) return std::make_pair(f, *v);
        if (v.error().code != ENOENT) return v.error();
    }
    return make_error(ENOENT, "none of the attributes exists");
}

std::string describe_devices(iio_context* ctx) {
    std::string out;
    const unsigned n = iio_context_get_devices_count(ctx);
    for (unsigned i = 0; i < n; ++i) {
        const iio_device* d = iio_context_get_device(ctx, i);
        const char* name = iio_device_get_name(d);
        const char* label = iio_device_get_label(d);
        bool gyro = false;
        for (unsigned c = 0; c < iio_device_get_channels_count(d); ++c) {
            const iio_channel* ch = iio_device_get_channel(d, c);
            gyro |= iio_channel_get_type(ch) == IIO_ANGL_VEL && iio_channel_is_scan_element(ch);
        }
        if (!out.empty()) out += ", ";
        out += std::string(iio_device_get_id(d)) + " (" + (name ? name : "?") + (label ? ", label " + std::string(label) : "") +
               (gyro ? ", anglvel" : "") + (iio_device_is_trigger(d) ? ", trigger" : "") + ")";
    }
    return out.empty() ? "no IIO devices" : "found " + out;
}

bool has_gyro_channels(const iio_device* d, bool scan_only) {
    for (unsigned c = 0; c < iio_device_get_channels_count(d); ++c) {
        const iio_channel* ch = iio_device_get_channel(d, c);
        if (iio_channel_get_type(ch) == IIO_ANGL_VEL && !iio_channel_is_output(ch) &&
            (!scan_only || iio_channel_is_scan_element(ch)))
            return true;
    }
    return false;
}

iio_channel* find_axis(iio_device* d, iio_chan_type type, iio_modifier mod) {
    for (unsigned c = 0; c < iio_device_get_channels_count(d); ++c) {
        iio_channel* ch = iio_device_get_channel(d, c);
        if (iio_channel_get_type(ch) == type && iio_channel_get_modifier(ch) == mod && !iio_channel_is_output(ch))
            return ch;
    }
    return nullptr;
}

ScanType scan_type_of(const iio_channel* ch) {
    const iio_data_format* f = iio_channel_get_data_format(ch);
    ScanType t;
    t.big_endian = f->is_be;
    t.is_signed = f->is_signed;
    t.bits = f->bits;
    t.storage_bits = f->length;
    t.shift = f->shift;
    t.repeat = f->repeat ? f->repeat : 1;
    return t;
}

int clock_from_name(const std::string& name) {
    if (name == "monotonic") return -1;
    if (name == "realtime") return CLOCK_REALTIME;
    if (name == "boottime") return CLOCK_BOOTTIME;
    if (name == "monotonic_raw") return CLOCK_MONOTONIC_RAW;
    if (name == "realtime_coarse") return CLOCK_REALTIME_COARSE;
    if (name == "monotonic_coarse") return CLOCK_MONOTONIC_COARSE;
    if (name == "tai") return CLOCK_TAI;
    return -2;
}

int64_t clock_ns(int clk) {
    timespec ts{};
    ::clock_gettime(clk, &ts);
    return int64_t(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// Scale and offset of one channel, per channel first, then shared.
Status read_conversion(const iio_device* dev, const std::string& dev_name, const iio_channel* ch,
                       const std::string& type, const char* axis, bool buffered, ChannelConversion& conv) {
    const std::string per = std::string("in_") + type + (axis ? std::string("_") + axis : "");
    const std::string shared = "in_" + type;
    auto sc = first_number(dev, {per + "_scale", shared + "_scale"});
    if (!sc.ok() && sc.error().code != ENOENT) return make_error(EINVAL, "iio: " + dev_name + ": " + sc.error().message);
    conv.scale = sc.ok() ? sc->second : 1.0;  // the ABI: no scale means the raw unit is already SI
    auto off = first_number(dev, {per + "_offset", shared + "_offset"});
    if (!off.ok() && off.error().code != ENOENT) return make_error(EINVAL, "iio: " + dev_name + ": " + off.error().message);
    conv.offset_lsb = off.ok() ? off->second : 0.0;
    if (!std::isfinite(conv.scale) || conv.scale == 0)
        return make_error(EINVAL, "iio: " + dev_name + ": " + per + " scale is zero or not finite");
    if (buffered) conv.type = scan_type_of(ch);
    return Ok{};
}

// The first mount matrix attribute that exists, else identity.
Status read_mount(const iio_device* dev, const std::string& dev_name, std::initializer_list<std::string> files, Mat3& out) {
    out = Mat3::Identity();
    for (const std::string& f : files) {
        auto text = read_attr(dev, f);
        if (!text.ok()) {
            if (text.error().code == ENOENT) continue;
            return make_error(text.error().code, "iio: " + dev_name + ": " + text.error().message);
        }
        auto m = parse_mount_matrix(*text);
        if (!m.ok()) return make_error(EINVAL, "iio: " + dev_name + ": " + f + ": " + m.error().message);
        out = *m;
        return Ok{};
    }
    return Ok{};
}

// Timestamps on CLOCK_MONOTONIC where the clock is selectable; otherwise the
// clock to map them from (-1: already monotonic). An unknown clock clears has_ts.
int select_timestamp_clock(iio_device* dev, const std::string& dev_name, bool& has_ts) {
    if (!has_ts || iio_device_attr_write(dev, "current_timestamp_clock", "monotonic") > 0) return -1;
    auto clk = read_attr(dev, "current_timestamp_clock");
    if (!clk.ok()) return CLOCK_REALTIME;  // no attribute at all: the kernel's default for IIO timestamps
    const int id = clock_from_name(*clk);
    if (id == -2) {
        std::fprintf(stderr, "gyrod: warning: %s: unknown timestamp clock '%s'; using arrival times\n",
                     dev_name.c_str(), clk->c_str());
        has_ts = false;
        return -1;
    }
    return id;
}

// Offsets of the wanted channels among the device's enabled scan channels, by
// the kernel's rule (not iio_buffer_first(): libiio 0.24 ignores `repeat` when
// it places the channels after a repeated one). Returns the scan size.
struct Placement {
    const iio_channel* ch;
    size_t* offset_bytes;
};
Result<size_t> place_enabled_channels(const iio_device* dev, const std::string& dev_name,
                                      const std::vector<Placement>& wanted) {
    struct Enabled {
        long index;
        const iio_channel* ch;
        ScanType type;
    };
    std::vector<Enabled> en;
    for (unsigned c = 0; c < iio_device_get_channels_count(dev); ++c) {
        const iio_channel* ch = iio_device_get_channel(dev, c);
        if (iio_channel_is_scan_element(ch) && iio_channel_is_enabled(ch) && iio_channel_get_index(ch) >= 0)
            en.push_back({iio_channel_get_index(ch), ch, scan_type_of(ch)});
    }
    std::sort(en.begin(), en.end(), [](const Enabled& a, const Enabled& b) { return a.index < b.index; });
    std::vector<ScanType> types;
    for (const auto& e : en) {
        if (e.type.storage_bits % 8 || e.type.storage_bits == 0 || e.type.storage_bits > 64)
            return make_error(EINVAL, "iio: " + dev_name + ": " + iio_channel_get_id(e.ch) + " has an unusable scan type " +
                                          format_scan_type(e.type));
        types.push_back(e.type);
    }
    const ScanLayout layout = compute_scan_layout(types);
    for (const Placement& w : wanted)
        for (size_t i = 0; i < en.size(); ++i)
            if (en[i].ch == w.ch) *w.offset_bytes = layout.offsets[i];
    return layout.scan_bytes;
}

}  // namespace

Result<IioOptions> iio_options_from_uri(SourceUri& uri) {
    IioOptions o;
    const std::string& path = uri.path();
    const size_t at = path.find('@');
    o.device = path.substr(0, at);
    if (at != std::string::npos) {
        o.context_uri = path.substr(at + 1);
        if (o.context_uri.empty()) return make_error(EINVAL, "source '" + uri.text() + "': empty context after '@'");
    }
    if (!uri.positional().empty())
        return make_error(EINVAL, "source '" + uri.text() + "': unexpected '" + uri.positional()[0] + "'");
    auto rate = uri.get_double("rate", 0, 0, 100000);
    if (!rate.ok()) return rate.error();
    o.rate_hz = *rate;
    auto trig = uri.get_string("trigger", "");
    if (!trig.ok()) return trig.error();
    o.trigger = *trig;
    auto accel = uri.get_string("accel", "");
    if (!accel.ok()) return accel.error();
    o.accel_device = *accel;
    auto mount = uri.get_string("mount", "");
    if (!mount.ok()) return mount.error();
    if (!mount->empty()) {
        std::string m = *mount;  // ':' between numbers, because ',' separates URI items
        std::replace(m.begin(), m.end(), ':', ',');
        auto mm = parse_mount_matrix(m);
        if (!mm.ok()) return make_error(EINVAL, "source '" + uri.text() + "': mount=: " + mm.error().message);
        o.has_mount_override = true;
        o.mount_override = *mm;
    }
    auto buffer_ms = uri.get_double("buffer_ms", 20, 0.1, 1000);
    if (!buffer_ms.ok()) return buffer_ms.error();
    o.buffer_s = *buffer_ms * 1e-3;
    auto timeout_ms = uri.get_double("timeout_ms", 500, 10, 60000);
    if (!timeout_ms.ok()) return timeout_ms.error();
    o.refill_timeout_s = *timeout_ms * 1e-3;
    auto poll = uri.get_double("poll_hz", 100, 1, 1000);
    if (!poll.ok()) return poll.error();
    o.poll_hz = *poll;
    if (auto st = uri.finish(); !st.ok()) return st.error();
    return o;
}

IioSource::IioSource(IioOptions options, std::string uri)
    : opt_(std::move(options)), uri_(std::move(uri)), ring_(8192) {
    // Stable across boots and across iio:deviceN renumbering: the name (or label), not the number.
    device_id_ = "iio-" + (opt_.device.empty() ? std::string("auto") : opt_.device);
    if (!opt_.context_uri.empty()) device_id_ += "@" + opt_.context_uri;
}

IioSource::~IioSource() {
    {
        std::lock_guard<std::mutex> lock(mu_);
        stop_ = true;
        if (buf_) iio_buffer_cancel(buf_);  // unblocks a pending refill
    }
    stop_cv_.notify_all();
    if (thread_.joinable()) thread_.join();
    disconnect();
}

Status IioSource::open() {
    wake_fd_.reset(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
    if (!wake_fd_.valid()) return make_error(errno, std::string("iio: eventfd: ") + std::strerror(errno));
    // The first connection is made here, so a wrong name or a bad attribute is a
    // clear startup error; later ones (after a loss) are the reader thread's.
    if (auto st = connect(); !st.ok()) {
        disconnect();
        return st;
    }
    opened_buffered_ = buffered_;
    if (opt_.device.empty()) {
        // Resolved now; keep it so a reconnect finds the same device.
        opt_.device = dev_name_;
        device_id_ = "iio-" + dev_name_ + (opt_.context_uri.empty() ? "" : "@" + opt_.context_uri);
    }
    thread_ = std::thread([this] { run(); });
    return Ok{};
}

Status IioSource::connect() {
    const std::string where = opt_.context_uri.empty() ? "local context" : "context " + opt_.context_uri;
    ctx_ = opt_.context_uri.empty() ? iio_create_local_context() : iio_create_context_from_uri(opt_.context_uri.c_str());
    if (!ctx_) return make_error(errno ? errno : EIO, "iio: cannot open the " + where + ": " + std::strerror(errno ? errno : EIO));
    (void)iio_context_set_timeout(ctx_, unsigned(std::lround(opt_.refill_timeout_s * 1000)));

    dev_ = nullptr;
    const unsigned n = iio_context_get_devices_count(ctx_);
    for (unsigned i = 0; i < n && !dev_; ++i) {
        iio_device* d = iio_context_get_device(ctx_, i);
        const char* name = iio_device_get_name(d);
        const char* label = iio_device_get_label(d);
        if (opt_.device.empty() ? has_gyro_channels(d, false)
                                : ((name && opt_.device == name) || (label && opt_.device == label)))
            dev_ = d;
    }
    if (!dev_)
        return make_error(ENODEV, "iio: " + (opt_.device.empty() ? std::string("no device with anglvel channels")
                                                                  : "no device named '" + opt_.device + "'") +
                                      " in the " + where + "; " + describe_devices(ctx_));
    const char* label = iio_device_get_label(dev_);
    const char* name = iio_device_get_name(dev_);
    dev_name_ = label ? label : (name ? name : iio_device_get_id(dev_));
    if (!has_gyro_channels(dev_, false)) return make_error(ENODEV, "iio: " + dev_name_ + " has no anglvel channels");

    // Channels: gyro x/y/z (required), accel and temperature where the device has them.
    const iio_modifier mods[3] = {IIO_MOD_X, IIO_MOD_Y, IIO_MOD_Z};
    for (int a = 0; a < 3; ++a) {
        gyro_[a] = {};
        gyro_[a].ch = find_axis(dev_, IIO_ANGL_VEL, mods[a]);
        if (!gyro_[a].ch) return make_error(ENODEV, "iio: " + dev_name_ + ": anglvel axis " + "xyz"[a] + " missing");
    }
    buffered_ = true;
    for (auto& g : gyro_) buffered_ = buffered_ && iio_channel_is_scan_element(g.ch);
    // A device that had a buffer and comes back without one is still appearing
    // (its sysfs groups are not all there); polling its _raw files now would
    // serve whatever they hold. Try again later.
    if (opened_buffered_ && !buffered_)
        return make_error(EAGAIN, "iio: " + dev_name_ + " is back without its buffer (still appearing?)");
    has_accel_ = opt_.accel_device.empty();  // accel=: the other device's, not this one's
    for (int a = 0; a < 3 && has_accel_; ++a) {
        accel_[a] = {};
        accel_[a].ch = find_axis(dev_, IIO_ACCEL, mods[a]);
        has_accel_ = has_accel_ && accel_[a].ch && (!buffered_ || iio_channel_is_scan_element(accel_[a].ch));
    }
    temp_ = {};
    temp_.ch = find_axis(dev_, IIO_TEMP, IIO_NO_MOD);
    has_temp_ = temp_.ch && (!buffered_ || iio_channel_is_scan_element(temp_.ch));
    ts_ch_ = buffered_ ? find_axis(dev_, IIO_TIMESTAMP, IIO_NO_MOD) : nullptr;
    has_ts_ = ts_ch_ && iio_channel_is_scan_element(ts_ch_);

    // Scale and offset: read at every connect (libiio caches format.scale from
    // the first scan, and a reprobed driver may differ).
    auto conversion = [&](Axis& ax, const std::string& type, const char* axis) {
        return read_conversion(dev_, dev_name_, ax.ch, type, axis, buffered_, ax.conv);
    };
    for (int a = 0; a < 3; ++a) {
        const char axis[2] = {"xyz"[a], 0};
        if (auto st = conversion(gyro_[a], "anglvel", axis); !st.ok()) return st;
        if (has_accel_)
            if (auto st = conversion(accel_[a], "accel", axis); !st.ok()) return st;
    }
    if (has_temp_)
        if (auto st = conversion(temp_, "temp", nullptr); !st.ok()) return st;

    // Mount matrix: in_anglvel_mount_matrix, then mount_matrix; mount= overrides.
    auto matrix = [&](std::initializer_list<std::string> files, Mat3& out) { return read_mount(dev_, dev_name_, files, out); };
    if (auto st = matrix({"in_anglvel_mount_matrix", "mount_matrix"}, mount_gyro_); !st.ok()) return st;
    if (auto st = matrix({"in_accel_mount_matrix", "mount_matrix"}, mount_accel_); !st.ok()) return st;
    if (opt_.has_mount_override) mount_gyro_ = mount_accel_ = opt_.mount_override;

    // Rate: set it if asked, then read what the driver applied.
    const std::string freq_files[] = {"in_anglvel_sampling_frequency", "sampling_frequency"};
    double rate_to_set = opt_.rate_hz;
    if (opt_.rate_hz > 0) {
        // Drivers round to a rate they support; pick it ourselves so the log says so.
        for (const char* f : {"in_anglvel_sampling_frequency_available", "sampling_frequency_available"}) {
            auto available = read_attr(dev_, f);
            if (!available.ok()) {
                if (available.error().code == ENOENT) continue;
                return make_error(available.error().code, "iio: " + dev_name_ + ": " + available.error().message);
            }
            auto nearest = nearest_available_rate(*available, opt_.rate_hz);
            if (!nearest.ok()) return make_error(EINVAL, "iio: " + dev_name_ + ": " + f + ": " + nearest.error().message);
            rate_to_set = *nearest;
            if (std::abs(rate_to_set - opt_.rate_hz) > 1e-6 * opt_.rate_hz)
                std::fprintf(stderr, "gyrod: warning: %s: rate=%g Hz is not offered (%s: %s); using the nearest, %g Hz\n",
                             dev_name_.c_str(), opt_.rate_hz, f, available->c_str(), rate_to_set);
            break;
        }
        char text[32];
        std::snprintf(text, sizeof text, "%.9g", rate_to_set);
        bool written = false;
        for (const std::string& f : freq_files)
            if (!written && iio_device_attr_write(dev_, f.c_str(), text) > 0) written = true;
        if (!written) return make_error(EINVAL, "iio: " + dev_name_ + ": cannot set sampling_frequency to " + text);
    }
    auto applied = first_number(dev_, {freq_files[0], freq_files[1]});
    if (!applied.ok() && applied.error().code != ENOENT)
        return make_error(EINVAL, "iio: " + dev_name_ + ": " + applied.error().message);
    double rate = 0;
    if (applied.ok() && applied->second > 0) {
        rate = applied->second;
        if (rate_to_set > 0 && std::abs(rate - rate_to_set) > 1e-6 * rate_to_set)
            std::fprintf(stderr, "gyrod: warning: %s: asked for %g Hz, the driver applied %g Hz\n", dev_name_.c_str(),
                         rate_to_set, rate);
    } else {
        rate = opt_.rate_hz > 0 ? opt_.rate_hz : 100.0;
        std::fprintf(stderr, "gyrod: warning: %s: no sampling_frequency attribute; assuming %g Hz\n", dev_name_.c_str(),
                     rate);
    }
    if (!buffered_) rate = std::min(rate, opt_.poll_hz);  // polled: as fast as we poll, no faster
    rate_hz_.store(rate, std::memory_order_relaxed);

    // Timestamps on CLOCK_MONOTONIC where the clock is selectable; otherwise mapped.
    ts_clock_ = select_timestamp_clock(dev_, dev_name_, has_ts_);

    if (!buffered_) {
        std::fprintf(stderr,
                     "gyrod: warning: %s: no buffer support; polling _raw attributes at %g Hz (timing is approximate)\n",
                     dev_name_.c_str(), rate);
        if (!opt_.accel_device.empty())
            std::fprintf(stderr, "gyrod: warning: %s: accel=%s is read only beside a buffered gyro; no accel\n",
                         dev_name_.c_str(), opt_.accel_device.c_str());
        return Ok{};
    }

    if (!opt_.trigger.empty()) {
        const iio_device* trig = iio_context_find_device(ctx_, opt_.trigger.c_str());
        if (!trig || !iio_device_is_trigger(trig))
            return make_error(ENODEV, "iio: no trigger named '" + opt_.trigger + "'; " + describe_devices(ctx_));
        if (int r = iio_device_set_trigger(dev_, trig); r < 0)
            return make_error(-r, "iio: " + dev_name_ + ": cannot attach trigger " + opt_.trigger + ": " + errno_text(r));
    }

    // Enable the scan channels we use, and only those.
    for (unsigned c = 0; c < iio_device_get_channels_count(dev_); ++c) iio_channel_disable(iio_device_get_channel(dev_, c));
    for (auto& g : gyro_) iio_channel_enable(g.ch);
    if (has_accel_)
        for (auto& a : accel_) iio_channel_enable(a.ch);
    if (has_temp_) iio_channel_enable(temp_.ch);
    if (has_ts_) {
        iio_channel_enable(ts_ch_);
        ts_type_ = scan_type_of(ts_ch_);
    }
    if (auto st = compute_layout(); !st.ok()) return st;
    // One refill covers at most buffer_s: latency matters more than syscalls.
    samples_per_refill_ = size_t(std::max(1.0, std::floor(rate * opt_.buffer_s)));
    iio_buffer* buf = iio_device_create_buffer(dev_, samples_per_refill_, false);
    {
        std::lock_guard<std::mutex> lock(mu_);  // the destructor may cancel it
        buf_ = buf;
    }
    if (!buf_) {
        const int e = errno ? errno : EIO;
        return make_error(e, "iio: " + dev_name_ + ": cannot create a buffer of " + std::to_string(samples_per_refill_) +
                                 " samples: " + std::strerror(e) +
                                 (opt_.trigger.empty() ? " (does the device need a trigger? name one with trigger=)" : ""));
    }
    if (int r = iio_buffer_set_blocking_mode(buf_, true); r < 0)
        return make_error(-r, "iio: " + dev_name_ + ": blocking mode: " + errno_text(r));
    const ptrdiff_t step = iio_buffer_step(buf_);
    if (step > 0 && size_t(step) != scan_bytes_)
        std::fprintf(stderr, "gyrod: warning: %s: libiio sizes a scan at %td bytes, the kernel at %zu; using the kernel's\n",
                     dev_name_.c_str(), step, scan_bytes_);
    staging_.assign(samples_per_refill_ * size_t(std::max<ptrdiff_t>(step, 1)) + scan_bytes_, 0);
    staging_.clear();  // capacity stays: no allocation per refill
    if (!opt_.accel_device.empty()) return connect_accel();
    return Ok{};
}

Status IioSource::connect_accel() {
    AccelDevice& a = accel_dev_;
    a = AccelDevice{};
    accel_stale_.store(false, std::memory_order_relaxed);
    for (unsigned i = 0; i < iio_context_get_devices_count(ctx_) && !a.dev; ++i) {
        iio_device* d = iio_context_get_device(ctx_, i);
        const char* name = iio_device_get_name(d);
        const char* label = iio_device_get_label(d);
        if ((name && opt_.accel_device == name) || (label && opt_.accel_device == label)) a.dev = d;
    }
    if (!a.dev)
        return make_error(ENODEV, "iio: accel=" + opt_.accel_device + ": no such device; " + describe_devices(ctx_));
    const char* label = iio_device_get_label(a.dev);
    const char* name = iio_device_get_name(a.dev);
    a.name = label ? label : (name ? name : iio_device_get_id(a.dev));
    const iio_modifier mods[3] = {IIO_MOD_X, IIO_MOD_Y, IIO_MOD_Z};
    for (int k = 0; k < 3; ++k) {
        a.axes[k].ch = find_axis(a.dev, IIO_ACCEL, mods[k]);
        if (!a.axes[k].ch || !iio_channel_is_scan_element(a.axes[k].ch))
            return make_error(ENODEV, "iio: accel=" + a.name + ": no buffered accel " + "xyz"[k] + " channel");
        const char axis[2] = {"xyz"[k], 0};
        if (auto st = read_conversion(a.dev, a.name, a.axes[k].ch, "accel", axis, true, a.axes[k].conv); !st.ok())
            return st;
    }
    if (auto st = read_mount(a.dev, a.name, {"in_accel_mount_matrix", "mount_matrix"}, a.mount); !st.ok()) return st;
    if (opt_.has_mount_override) a.mount = opt_.mount_override;
    auto rate = first_number(a.dev, {"in_accel_sampling_frequency", "sampling_frequency"});
    if (!rate.ok() && rate.error().code != ENOENT) return make_error(EINVAL, "iio: " + a.name + ": " + rate.error().message);
    a.rate_hz = rate.ok() && rate->second > 0 ? rate->second : rate_hz_.load(std::memory_order_relaxed);
    a.ts_ch = find_axis(a.dev, IIO_TIMESTAMP, IIO_NO_MOD);
    a.has_ts = a.ts_ch && iio_channel_is_scan_element(a.ts_ch);
    a.ts_clock = select_timestamp_clock(a.dev, a.name, a.has_ts);

    for (unsigned c = 0; c < iio_device_get_channels_count(a.dev); ++c) iio_channel_disable(iio_device_get_channel(a.dev, c));
    std::vector<Placement> wanted;
    for (auto& ax : a.axes) {
        iio_channel_enable(ax.ch);
        wanted.push_back({ax.ch, &ax.conv.offset_bytes});
    }
    if (a.has_ts) {
        iio_channel_enable(a.ts_ch);
        a.ts_type = scan_type_of(a.ts_ch);
        wanted.push_back({a.ts_ch, &a.ts_offset});
    }
    auto bytes = place_enabled_channels(a.dev, a.name, wanted);
    if (!bytes.ok()) return bytes.error();
    a.scan_bytes = *bytes;
    const size_t samples = size_t(std::max(1.0, std::floor(a.rate_hz * opt_.buffer_s)));
    a.buf = iio_device_create_buffer(a.dev, samples, false);
    if (!a.buf) {
        const int e = errno ? errno : EIO;
        return make_error(e, "iio: accel=" + a.name + ": cannot create a buffer: " + std::strerror(e));
    }
    // Never waits: the gyro refill paces the thread, the accel is read after it.
    if (int r = iio_buffer_set_blocking_mode(a.buf, false); r < 0)
        return make_error(-r, "iio: accel=" + a.name + ": non-blocking mode: " + errno_text(r));
    a.staging.reserve(samples * std::max<size_t>(a.scan_bytes, size_t(std::max<ptrdiff_t>(iio_buffer_step(a.buf), 1))) +
                      a.scan_bytes);
    a.last_data_ns = monotonic_ns();
    mount_accel_ = a.mount;
    std::fprintf(stderr, "gyrod: %s: accel from %s at %g Hz\n", dev_name_.c_str(), a.name.c_str(), a.rate_hz);
    return Ok{};
}

void IioSource::drain_accel() {
    AccelDevice& a = accel_dev_;
    if (!a.buf || a.scan_bytes == 0) return;
    const int64_t now = monotonic_ns();
    for (int round = 0; round < 16; ++round) {
        const ssize_t n = iio_buffer_refill(a.buf);
        if (n <= 0) break;  // -EAGAIN: nothing yet; other errors show as staleness below
        const auto* data = static_cast<const uint8_t*>(iio_buffer_start(a.buf));
        const size_t len = std::min(size_t(n), size_t(static_cast<const uint8_t*>(iio_buffer_end(a.buf)) - data));
        const size_t room = a.staging.capacity() - a.staging.size();
        a.staging.insert(a.staging.end(), data, data + std::min(len, room));
        const size_t count = a.staging.size() / a.scan_bytes;
        const int64_t clock_offset = a.has_ts && a.ts_clock >= 0 ? clock_ns(a.ts_clock) - now : 0;
        for (size_t i = 0; i < count; ++i) {
            const uint8_t* p = a.staging.data() + i * a.scan_bytes;
            const Vec3 v(convert_channel(p, a.axes[0].conv), convert_channel(p, a.axes[1].conv),
                         convert_channel(p, a.axes[2].conv));
            const int64_t t = a.has_ts ? decode_scan_element(p + a.ts_offset, a.ts_type) - clock_offset
                                       : now - int64_t(double(count - 1 - i) * 1e9 / a.rate_hz);
            a.t_ns[a.next] = t;
            a.value[a.next] = v;
            a.next = (a.next + 1) % AccelDevice::kRecent;
            a.count = std::min(a.count + 1, AccelDevice::kRecent);
        }
        a.staging.erase(a.staging.begin(), a.staging.begin() + long(count * a.scan_bytes));
        if (count > 0) a.last_data_ns = now;
    }
    const bool stale = double(now - a.last_data_ns) * 1e-9 > opt_.accel_stale_s;
    if (stale != accel_stale_.load(std::memory_order_relaxed))
        std::fprintf(stderr, stale ? "gyrod: warning: %s: no data from accel device %s; gyro rates go on without accel\n"
                                   : "gyrod: %s: accel data from %s again\n",
                     device_id_.c_str(), a.name.c_str());
    accel_stale_.store(stale, std::memory_order_relaxed);
}

bool IioSource::accel_at(int64_t t_ns, Vec3& accel_sensor) const {
    const AccelDevice& a = accel_dev_;
    if (a.count == 0 || accel_stale_.load(std::memory_order_relaxed)) return false;
    // Newest first: the latest reading at or before t_ns, else the oldest kept.
    size_t idx = (a.next + AccelDevice::kRecent - 1) % AccelDevice::kRecent;
    for (size_t k = 0; k < a.count; ++k) {
        if (a.t_ns[idx] <= t_ns || k + 1 == a.count) break;
        idx = (idx + AccelDevice::kRecent - 1) % AccelDevice::kRecent;
    }
    // A reading held past a few periods would look, to the stillness test, like
    // a mean that jumped by one sample's noise: better no accel than a stale one.
    const double max_age_ns = (2 * opt_.buffer_s + 3.0 / a.rate_hz) * 1e9;
    if (double(t_ns - a.t_ns[idx]) > max_age_ns) return false;
    accel_sensor = a.value[idx];
    return true;
}

Status IioSource::compute_layout() {
    std::vector<Placement> wanted;
    for (auto& g : gyro_) wanted.push_back({g.ch, &g.conv.offset_bytes});
    if (has_accel_)
        for (auto& a : accel_) wanted.push_back({a.ch, &a.conv.offset_bytes});
    if (has_temp_) wanted.push_back({temp_.ch, &temp_.conv.offset_bytes});
    if (has_ts_) wanted.push_back({ts_ch_, &ts_offset_});
    auto bytes = place_enabled_channels(dev_, dev_name_, wanted);
    if (!bytes.ok()) return bytes.error();
    scan_bytes_ = *bytes;
    return Ok{};
}

void IioSource::disconnect() {
    std::lock_guard<std::mutex> lock(mu_);
    if (buf_) iio_buffer_destroy(buf_);
    buf_ = nullptr;
    if (accel_dev_.buf) iio_buffer_destroy(accel_dev_.buf);
    accel_dev_.buf = nullptr;
    accel_dev_.dev = nullptr;
    if (ctx_) iio_context_destroy(ctx_);
    ctx_ = nullptr;
    dev_ = nullptr;
}

void IioSource::fault(const std::string& what) {
    std::lock_guard<std::mutex> lock(mu_);
    if (health_.connected || health_.last_error != what)
        std::fprintf(stderr, "gyrod: error: %s: %s; serving on, retrying\n", device_id_.c_str(), what.c_str());
    health_.connected = false;
    health_.last_error = what;
}

bool IioSource::sleep_for(double seconds) {
    std::unique_lock<std::mutex> lock(mu_);
    return !stop_cv_.wait_for(lock, std::chrono::duration<double>(seconds), [this] { return stop_.load(); });
}

void IioSource::run() {
    double backoff_s = 0.1;
    double stalled_s = 0;
    while (!stop_) {
        if (!ctx_) {
            if (!sleep_for(backoff_s)) break;
            backoff_s = std::min(backoff_s * 2, opt_.retry_max_s);
            if (auto st = connect(); !st.ok()) {
                disconnect();
                fault(st.error().message);
                continue;
            }
            backoff_s = 0.1;
            stalled_s = 0;
            {
                std::lock_guard<std::mutex> lock(mu_);
                ++health_.reconnects;
                health_.connected = true;
                std::fprintf(stderr, "gyrod: %s: device is back (%s at %g Hz)\n", device_id_.c_str(), dev_name_.c_str(),
                             rate_hz_.load());
            }
            after_outage_ = true;
            generation_.fetch_add(1, std::memory_order_release);
        }
        if (!buffered_) {
            poll_raw();
            continue;
        }
        const ssize_t n = iio_buffer_refill(buf_);
        if (stop_) break;
        if (n == -ETIMEDOUT || n == -EAGAIN) {
            stalled_s += opt_.refill_timeout_s;
            {
                std::lock_guard<std::mutex> lock(mu_);
                ++health_.stalls;
                if (!stalled_) std::fprintf(stderr, "gyrod: warning: %s: no data for %.1f s (stalled)\n", device_id_.c_str(), stalled_s);
            }
            stalled_ = true;
            after_outage_ = true;
            // A removed device looks like a stall (the kernel's poll just stops
            // reporting data), so ask sysfs: gone, or re-probed with the buffer off?
            char en[16] = {0};
            const ssize_t r = iio_device_buffer_attr_read(dev_, "enable", en, sizeof en);
            if (r < 0 && (r == -ENOENT || r == -ENODEV)) {
                fault("device removed (" + dev_name_ + " is gone from sysfs)");
                disconnect();
            } else if (r > 0 && en[0] == '0') {
                fault("device was reset (its buffer is disabled); reopening");
                disconnect();
            } else if (stalled_s >= opt_.reopen_after_s) {  // a wedged driver or trigger: start over
                fault("stalled for " + std::to_string(int(stalled_s)) + " s; reopening");
                disconnect();
            }
            continue;
        }
        if (n < 0) {
            fault("read failed: " + errno_text(n) + " (device removed?)");
            disconnect();
            continue;
        }
        if (stalled_) {
            std::fprintf(stderr, "gyrod: %s: data flowing again after %.1f s\n", device_id_.c_str(), stalled_s);
            stalled_ = false;
        }
        stalled_s = 0;
        drain_accel();
        read_buffer(size_t(n));
        wake();
    }
}

void IioSource::read_buffer(size_t n_bytes) {
    const auto* data = static_cast<const uint8_t*>(iio_buffer_start(buf_));
    n_bytes = std::min(n_bytes, size_t(static_cast<const uint8_t*>(iio_buffer_end(buf_)) - data));
    if (scan_bytes_ == 0) return;
    // Scans are a byte stream: a refill need not end on a scan boundary when
    // libiio and the kernel disagree on the scan size, so carry the remainder.
    const size_t room = staging_.capacity() - staging_.size();
    staging_.insert(staging_.end(), data, data + std::min(n_bytes, room));
    const size_t count = staging_.size() / scan_bytes_;
    // Without device timestamps: the buffer completed now, one sample period apart.
    const int64_t arrival = monotonic_ns();
    const int64_t clock_offset = has_ts_ && ts_clock_ >= 0 ? clock_ns(ts_clock_) - arrival : 0;
    const double period_ns = 1e9 / rate_hz_.load(std::memory_order_relaxed);
    for (size_t i = 0; i < count; ++i) {
        const uint8_t* p = staging_.data() + i * scan_bytes_;
        const Vec3 g(convert_channel(p, gyro_[0].conv), convert_channel(p, gyro_[1].conv),
                     convert_channel(p, gyro_[2].conv));
        Vec3 acc = Vec3::Zero();
        if (has_accel_)
            acc = Vec3(convert_channel(p, accel_[0].conv), convert_channel(p, accel_[1].conv),
                       convert_channel(p, accel_[2].conv));
        const double temp_c = has_temp_ ? convert_channel(p, temp_.conv) * 1e-3 : 0;  // IIO temperature is milli degC
        const int64_t t_ns = has_ts_ ? decode_scan_element(p + ts_offset_, ts_type_) - clock_offset
                                     : arrival - int64_t(double(count - 1 - i) * period_ns);
        bool with_accel = has_accel_;
        if (accel_dev_.buf) with_accel = accel_at(t_ns, acc);
        emit(g, t_ns, with_accel, acc, has_temp_, temp_c);
    }
    staging_.erase(staging_.begin(), staging_.begin() + long(count * scan_bytes_));
}

void IioSource::poll_raw() {
    const double hz = rate_hz_.load(std::memory_order_relaxed);
    auto raw = [&](const Axis& ax, double& out) {
        double v = 0;
        if (iio_channel_attr_read_double(ax.ch, "raw", &v) != 0) return false;
        out = (v + ax.conv.offset_lsb) * ax.conv.scale;
        return true;
    };
    Vec3 g, acc = Vec3::Zero();
    double t = 0;
    bool ok = raw(gyro_[0], g.x()) && raw(gyro_[1], g.y()) && raw(gyro_[2], g.z());
    bool accel_ok = has_accel_ && raw(accel_[0], acc.x()) && raw(accel_[1], acc.y()) && raw(accel_[2], acc.z());
    bool temp_ok = has_temp_ && raw(temp_, t);
    if (!ok) {
        fault("reading in_anglvel_*_raw failed (device removed?)");
        disconnect();
        return;
    }
    after_outage_ = true;  // polling jitter is not an overrun
    emit(g, monotonic_ns(), accel_ok, acc, temp_ok, t * 1e-3);
    wake();
    (void)sleep_for(1.0 / hz);
}

void IioSource::emit(Vec3 gyro_sensor, int64_t t_ns, bool has_accel, const Vec3& accel_sensor, bool has_temp,
                     double temp_c) {
    Sample s;
    const double period_ns = 1e9 / rate_hz_.load(std::memory_order_relaxed);
    if (last_t_ns_ != 0) {
        const double dt = double(t_ns - last_t_ns_);
        if (dt <= 0) {  // a clock step or a driver bug: keep the sample, repair its time
            std::lock_guard<std::mutex> lock(mu_);
            ++health_.time_errors;
            t_ns = last_t_ns_ + int64_t(period_ns);
        } else if (dt > 1.5 * period_ns) {
            // Samples missing: the sequence jumps so the loop counts the gap; outside
            // an outage they were lost in the kernel buffer (an overrun).
            const auto missing = uint64_t(std::llround(dt / period_ns)) - 1;
            next_seq_ += missing;
            if (!after_outage_) {
                std::lock_guard<std::mutex> lock(mu_);
                health_.overruns += missing;
            }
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
        accel_samples_.fetch_add(1, std::memory_order_relaxed);
        accel_norm_m_s2_.store(s.accel_m_s2.norm(), std::memory_order_relaxed);
    }
    s.has_temp = has_temp;
    s.temp_c = temp_c;
    if (!ring_.push(s)) {
        std::lock_guard<std::mutex> lock(mu_);
        ++health_.overruns;  // the event loop fell behind by a whole ring
    }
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
    if (!ring_.empty()) {  // more than fit: stay readable
        const uint64_t one = 1;
        (void)!::write(wake_fd_.get(), &one, sizeof one);
    }
    return n;
}

SourceHealth IioSource::health() const {
    SourceHealth h;
    {
        std::lock_guard<std::mutex> lock(mu_);
        h = health_;
    }
    h.extra.emplace_back("accel_samples", double(accel_samples_.load(std::memory_order_relaxed)));
    h.extra.emplace_back("accel_norm_m_s2", accel_norm_m_s2_.load(std::memory_order_relaxed));
    if (!opt_.accel_device.empty()) h.extra.emplace_back("accel_stale", accel_stale_.load() ? 1.0 : 0.0);
    return h;
}

}  // namespace gyrod
