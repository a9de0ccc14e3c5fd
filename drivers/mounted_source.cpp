#include "drivers/mounted_source.h"

#include <algorithm>

#include "drivers/iio_scan.h"

namespace gyrod {

Result<std::optional<Mat3>> take_mount(SourceUri& uri) {
    std::string text;
    uri.take("mount", text);
    if (text.empty()) return std::optional<Mat3>{};
    std::replace(text.begin(), text.end(), ':', ',');  // ',' separates URI items, so ':' separates numbers
    auto m = parse_mount_matrix(text);
    if (!m.ok()) return uri.error("mount=: " + m.error().message);
    return std::optional<Mat3>(*m);
}

Result<size_t> MountedSource::read(std::span<Sample> out) {
    auto n = inner_->read(out);
    if (!n.ok()) return n;
    for (size_t i = 0; i < *n; ++i) {
        Sample& s = out[i];
        s.gyro_rad_s = to_body_ * s.gyro_rad_s;
        if (s.has_accel) s.accel_m_s2 = to_body_ * s.accel_m_s2;
    }
    return n;
}

}  // namespace gyrod
