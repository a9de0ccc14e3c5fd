#include "drivers/iio_discovery.h"

#include <iio.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "model/base/text.h"

namespace gyrod::iio {

std::string errno_text(long code) { return std::strerror(int(code < 0 ? -code : code)); }

namespace {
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

Result<double> read_number(const iio_device* dev, const std::string& file) {
    auto s = read_attr(dev, file);
    if (!s.ok()) return s.error();
    double v = 0;
    if (!parse_double(*s, v)) return make_error(EINVAL, file + ": cannot parse '" + *s + "' as a number");
    return v;
}

Error device_error(const std::string& dev_name, const Error& e, int code = 0) {
    return make_error(code ? code : e.code, "iio: " + dev_name + ": " + e.message);
}
}  // namespace

Result<iio_context*> open_context(const std::string& uri, double timeout_s) {
    const std::string where = uri.empty() ? "local context" : "context " + uri;
    iio_context* ctx = uri.empty() ? iio_create_local_context() : iio_create_context_from_uri(uri.c_str());
    const int e = errno ? errno : EIO;
    if (!ctx) return make_error(e, "iio: cannot open the " + where + ": " + std::strerror(e));
    (void)iio_context_set_timeout(ctx, unsigned(std::lround(timeout_s * 1000)));
    return ctx;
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
        out += std::string(iio_device_get_id(d)) + " (" + (name ? name : "?") +
               (label ? ", label " + std::string(label) : "") + (gyro ? ", anglvel" : "") +
               (iio_device_is_trigger(d) ? ", trigger" : "") + ")";
    }
    return out.empty() ? "no IIO devices" : "found " + out;
}

bool has_gyro_channels(const iio_device* d) {
    for (unsigned c = 0; c < iio_device_get_channels_count(d); ++c) {
        const iio_channel* ch = iio_device_get_channel(d, c);
        if (iio_channel_get_type(ch) == IIO_ANGL_VEL && !iio_channel_is_output(ch)) return true;
    }
    return false;
}

iio_device* find_device(iio_context* ctx, const std::string& name_or_label) {
    for (unsigned i = 0; i < iio_context_get_devices_count(ctx); ++i) {
        iio_device* d = iio_context_get_device(ctx, i);
        const char* name = iio_device_get_name(d);
        const char* label = iio_device_get_label(d);
        if ((name && name_or_label == name) || (label && name_or_label == label)) return d;
    }
    return nullptr;
}

iio_device* find_first_gyro(iio_context* ctx) {
    for (unsigned i = 0; i < iio_context_get_devices_count(ctx); ++i)
        if (iio_device* d = iio_context_get_device(ctx, i); has_gyro_channels(d)) return d;
    return nullptr;
}

std::string display_name(const iio_device* dev) {
    const char* label = iio_device_get_label(dev);
    const char* name = iio_device_get_name(dev);
    return label ? label : (name ? name : iio_device_get_id(dev));
}

std::string parent_bus_address(const iio_device* dev, const std::string& sysfs_devices) {
    char target[512];
    const std::string link = sysfs_devices + "/" + iio_device_get_id(dev);
    const ssize_t n = ::readlink(link.c_str(), target, sizeof target - 1);
    if (n <= 0) return {};
    std::string t(target, size_t(n));
    const size_t last = t.rfind('/');
    if (last == std::string::npos || last == 0) return {};
    const size_t prev = t.rfind('/', last - 1);
    const std::string parent =
        t.substr(prev == std::string::npos ? 0 : prev + 1, last - (prev == std::string::npos ? 0 : prev + 1));
    // Devices with no bus parent sit under .../iio/ or directly under devices/.
    if (parent.empty() || parent == "." || parent == ".." || parent == "iio" || parent == "devices") return {};
    return parent;
}

iio_channel* find_channel(iio_device* d, int type, int mod) {
    for (unsigned c = 0; c < iio_device_get_channels_count(d); ++c) {
        iio_channel* ch = iio_device_get_channel(d, c);
        if (iio_channel_get_type(ch) == iio_chan_type(type) && iio_channel_get_modifier(ch) == iio_modifier(mod) &&
            !iio_channel_is_output(ch))
            return ch;
    }
    return nullptr;
}

bool find_xyz(iio_device* dev, int type, Channel out[3]) {
    const iio_modifier mods[3] = {IIO_MOD_X, IIO_MOD_Y, IIO_MOD_Z};
    bool all = true;
    for (int a = 0; a < 3; ++a) {
        out[a] = {};
        out[a].ch = find_channel(dev, type, mods[a]);
        all = all && out[a].ch;
    }
    return all;
}

bool is_scan_element(const iio_channel* ch) { return ch && iio_channel_is_scan_element(ch); }

Result<std::string> read_attr(const iio_device* dev, const std::string& file) {
    char buf[512];
    const ssize_t n = iio_device_attr_read(dev, file.c_str(), buf, sizeof buf);
    if (n < 0) return make_error(int(-n), file + ": " + errno_text(n));
    std::string s(buf, strnlen(buf, sizeof buf));
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
    return s;
}

Result<std::pair<std::string, double>> first_number(const iio_device* dev, std::initializer_list<std::string> files) {
    for (const std::string& f : files) {
        auto v = read_number(dev, f);
        if (v.ok()) return std::make_pair(f, *v);
        if (v.error().code != ENOENT) return v.error();
    }
    return make_error(ENOENT, "none of the attributes exists");
}

Status read_conversion(const iio_device* dev, const std::string& dev_name, Channel& c, const std::string& type,
                       const char* axis, bool buffered) {
    const std::string per = std::string("in_") + type + (axis ? std::string("_") + axis : "");
    const std::string shared = "in_" + type;
    auto sc = first_number(dev, {per + "_scale", shared + "_scale"});
    if (!sc.ok() && sc.error().code != ENOENT) return device_error(dev_name, sc.error(), EINVAL);
    c.conv.scale = sc.ok() ? sc->second : 1.0;  // the ABI: no scale means the raw unit is already SI
    auto off = first_number(dev, {per + "_offset", shared + "_offset"});
    if (!off.ok() && off.error().code != ENOENT) return device_error(dev_name, off.error(), EINVAL);
    c.conv.offset_lsb = off.ok() ? off->second : 0.0;
    if (!std::isfinite(c.conv.scale) || c.conv.scale == 0)
        return make_error(EINVAL, "iio: " + dev_name + ": " + per + " scale is zero or not finite");
    if (buffered) c.conv.type = scan_type_of(c.ch);
    return Ok{};
}

Status read_mount(const iio_device* dev, const std::string& dev_name, std::initializer_list<std::string> files,
                  Mat3& out) {
    out = Mat3::Identity();
    for (const std::string& f : files) {
        auto text = read_attr(dev, f);
        if (!text.ok()) {
            if (text.error().code == ENOENT) continue;
            return device_error(dev_name, text.error());
        }
        auto m = parse_mount_matrix(*text);
        if (!m.ok()) return make_error(EINVAL, "iio: " + dev_name + ": " + f + ": " + m.error().message);
        out = *m;
        return Ok{};
    }
    return Ok{};
}

namespace {
// The rate the driver would apply for wanted_hz, by its *_available list; the
// wanted rate itself when the driver lists none.
Result<double> nearest_offered_rate(iio_device* dev, const std::string& dev_name, double wanted_hz, const Logger& log) {
    for (const char* f : {"in_anglvel_sampling_frequency_available", "sampling_frequency_available"}) {
        auto available = read_attr(dev, f);
        if (!available.ok()) {
            if (available.error().code == ENOENT) continue;
            return device_error(dev_name, available.error());
        }
        auto nearest = nearest_available_rate(*available, wanted_hz);
        if (!nearest.ok()) return make_error(EINVAL, "iio: " + dev_name + ": " + f + ": " + nearest.error().message);
        if (std::abs(*nearest - wanted_hz) > 1e-6 * wanted_hz)
            log.warn("rate=%g Hz is not offered (%s: %s); using the nearest, %g Hz", wanted_hz, f, available->c_str(),
                     *nearest);
        return *nearest;
    }
    return wanted_hz;
}
}  // namespace

Result<double> apply_rate(iio_device* dev, const std::string& dev_name, double wanted_hz, const Logger& log,
                          std::initializer_list<std::string> freq_files) {
    double to_set = 0;
    if (wanted_hz > 0) {
        auto nearest = nearest_offered_rate(dev, dev_name, wanted_hz, log);
        if (!nearest.ok()) return nearest.error();
        to_set = *nearest;
        char text[32];
        std::snprintf(text, sizeof text, "%.9g", to_set);
        bool written = false;
        for (const std::string& f : freq_files)
            if (!written && iio_device_attr_write(dev, f.c_str(), text) > 0) written = true;
        if (!written) return make_error(EINVAL, "iio: " + dev_name + ": cannot set sampling_frequency to " + text);
    }
    auto applied = first_number(dev, freq_files);
    if (!applied.ok() && applied.error().code != ENOENT) return device_error(dev_name, applied.error(), EINVAL);
    if (!applied.ok() || applied->second <= 0) return 0.0;  // the device does not say
    if (to_set > 0 && std::abs(applied->second - to_set) > 1e-6 * to_set)
        log.warn("asked for %g Hz, the driver applied %g Hz", to_set, applied->second);
    return applied->second;
}

void select_timestamp_clock(iio_device* dev, const Logger& log, Timestamp& ts) {
    ts.clock = -1;
    if (!ts.present() || iio_device_attr_write(dev, "current_timestamp_clock", "monotonic") > 0) return;
    auto clk = read_attr(dev, "current_timestamp_clock");
    if (!clk.ok()) {  // no attribute at all: the kernel's default for IIO timestamps
        ts.clock = CLOCK_REALTIME;
        return;
    }
    const int id = clock_from_name(*clk);
    if (id == -2) {
        log.warn("unknown timestamp clock '%s'; using arrival times", clk->c_str());
        ts.ch = nullptr;
        return;
    }
    ts.clock = id;
}

Result<size_t> enable_and_place(iio_device* dev, const std::string& dev_name, std::vector<Channel*> channels,
                                Timestamp* ts) {
    for (unsigned c = 0; c < iio_device_get_channels_count(dev); ++c)
        iio_channel_disable(iio_device_get_channel(dev, c));
    for (Channel* c : channels) iio_channel_enable(c->ch);
    if (ts && ts->present()) {
        iio_channel_enable(ts->ch);
        ts->type = scan_type_of(ts->ch);
    }
    // Offsets by the kernel's rule, not iio_buffer_first(): libiio 0.24
    // ignores `repeat` when it places the channels after a repeated one.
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
            return make_error(EINVAL, "iio: " + dev_name + ": " + iio_channel_get_id(e.ch) +
                                          " has an unusable scan type " + format_scan_type(e.type));
        types.push_back(e.type);
    }
    const ScanLayout layout = compute_scan_layout(types);
    for (size_t i = 0; i < en.size(); ++i) {
        for (Channel* c : channels)
            if (en[i].ch == c->ch) c->conv.offset_bytes = layout.offsets[i];
        if (ts && ts->present() && en[i].ch == ts->ch) ts->offset_bytes = layout.offsets[i];
    }
    return layout.scan_bytes;
}

}  // namespace gyrod::iio
