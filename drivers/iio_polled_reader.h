// A device without buffer support: its _raw attributes, read one by one at
// poll_hz. The read time stands for the sample time, so timing is approximate.
#pragma once
#include "drivers/iio_discovery.h"

namespace gyrod {

struct IioPolledSample {
    Vec3 gyro_sensor = Vec3::Zero();
    bool has_accel = false;
    Vec3 accel_sensor = Vec3::Zero();
    bool has_temp = false;
    double temp_c = 0;
};

class IioPolledReader {
public:
    // Channels of the connected device; accel or temp nullptr when absent.
    void set_channels(const iio::Channel* gyro, const iio::Channel* accel, const iio::Channel* temp);
    // False when the gyro could not be read (the device is gone).
    bool read(IioPolledSample& out) const;

private:
    const iio::Channel* gyro_ = nullptr;
    const iio::Channel* accel_ = nullptr;
    const iio::Channel* temp_ = nullptr;
};

}  // namespace gyrod
