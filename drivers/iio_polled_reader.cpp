#include "drivers/iio_polled_reader.h"

#include <iio.h>

namespace gyrod {

namespace {
bool read_raw(const iio::Channel& c, double& out) {
    double v = 0;
    if (iio_channel_attr_read_double(c.ch, "raw", &v) != 0) return false;
    out = (v + c.conv.offset_lsb) * c.conv.scale;
    return true;
}

bool read_xyz(const iio::Channel* c, Vec3& out) {
    return read_raw(c[0], out.x()) && read_raw(c[1], out.y()) && read_raw(c[2], out.z());
}
}  // namespace

void IioPolledReader::set_channels(const iio::Channel* gyro, const iio::Channel* accel, const iio::Channel* temp) {
    gyro_ = gyro;
    accel_ = accel;
    temp_ = temp;
}

bool IioPolledReader::read(IioPolledSample& out) const {
    if (!gyro_ || !read_xyz(gyro_, out.gyro_sensor)) return false;
    out.has_accel = accel_ && read_xyz(accel_, out.accel_sensor);
    double t = 0;
    out.has_temp = temp_ && read_raw(*temp_, t);
    out.temp_c = t * 1e-3;  // IIO temperature is milli degC
    return true;
}

}  // namespace gyrod
