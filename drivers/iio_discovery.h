// IIO discovery on libiio objects: find the device, its channels, their
// scale/offset and scan types, the mount matrix, the sampling rate and the
// timestamp clock, and where each enabled channel sits in a scan. No
// buffers and no threads: the readers (iio_buffer_reader.h,
// iio_polled_reader.h) and the source (iio_source.h) use what this finds.
// Errors name the device and the attribute file.
#pragma once
#include <initializer_list>
#include <string>
#include <vector>

#include "drivers/iio_scan.h"
#include "model/base/log.h"
#include "model/base/result.h"
#include "model/types.h"

struct iio_context;
struct iio_device;
struct iio_channel;

namespace gyrod::iio {

// One channel as read: the libiio handle and how to turn its raw value into SI.
struct Channel {
    iio_channel* ch = nullptr;
    ChannelConversion conv;  // offset_bytes filled when the scan layout is known
};

// The device's timestamp scan channel, and the clock its values are on.
struct Timestamp {
    iio_channel* ch = nullptr;  // nullptr: no timestamps, arrival times are used
    ScanType type;
    size_t offset_bytes = 0;
    int clock = -1;  // clockid to map from; -1: already CLOCK_MONOTONIC
    bool present() const { return ch != nullptr; }
};

// The libiio context of `uri` ("" = local), with refill timeout `timeout_s`.
Result<iio_context*> open_context(const std::string& uri, double timeout_s);
std::string describe_devices(iio_context* ctx);  // "found iio:device0 (bmi160, anglvel), ..."

// By name or label; nullptr if none.
iio_device* find_device(iio_context* ctx, const std::string& name_or_label);
// The first device with anglvel channels; nullptr if none.
iio_device* find_first_gyro(iio_context* ctx);
// Label, else name, else the id: how gyrod calls the device.
std::string display_name(const iio_device* dev);
bool has_gyro_channels(const iio_device* dev);
// The bus address of the device's parent in the local sysfs ("1-0068" for an
// I2C chip at 0x68 on bus 1, "spi0.0"): what identifies the chip across boots
// and iio:deviceN renumbering. "" when it cannot be told (a network context).
std::string parent_bus_address(const iio_device* dev, const std::string& sysfs_devices = "/sys/bus/iio/devices");

iio_channel* find_channel(iio_device* dev, int iio_chan_type, int iio_modifier);
// The x, y, z input channels of a type (anglvel, accel); false if one is missing.
bool find_xyz(iio_device* dev, int iio_chan_type, Channel out[3]);
bool is_scan_element(const iio_channel* ch);

Result<std::string> read_attr(const iio_device* dev, const std::string& file);
// The first of the files that exists, as a number: ENOENT if none exists.
Result<std::pair<std::string, double>> first_number(const iio_device* dev, std::initializer_list<std::string> files);

// Scale and offset of `type` ("anglvel"), per axis first, then shared; the
// scan type too when buffered.
Status read_conversion(const iio_device* dev, const std::string& dev_name, Channel& c, const std::string& type,
                       const char* axis, bool buffered);
// The first mount-matrix attribute that exists, else identity.
Status read_mount(const iio_device* dev, const std::string& dev_name, std::initializer_list<std::string> files,
                  Mat3& out);

// Sets the rate (the nearest the driver offers) when wanted_hz > 0, then
// returns the rate the driver applied (fallback_hz if it does not say).
Result<double> apply_rate(iio_device* dev, const std::string& dev_name, double wanted_hz, const Logger& log,
                          std::initializer_list<std::string> freq_files = {"in_anglvel_sampling_frequency",
                                                                           "sampling_frequency"});

// Timestamps on CLOCK_MONOTONIC where the clock is selectable; otherwise the
// clock to map them from. An unknown clock drops the timestamps.
void select_timestamp_clock(iio_device* dev, const Logger& log, Timestamp& ts);

// Enables exactly these scan channels (all others off) and places them by the
// kernel's rule. Returns the scan size in bytes.
Result<size_t> enable_and_place(iio_device* dev, const std::string& dev_name, std::vector<Channel*> channels,
                                Timestamp* ts);

std::string errno_text(long code);

}  // namespace gyrod::iio
