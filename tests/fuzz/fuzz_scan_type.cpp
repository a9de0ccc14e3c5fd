// The IIO scan-type, mount-matrix and available-rates parsers; a parsed type round-trips
// through format and decodes any bytes without reading past its element.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string_view>

#include "drivers/iio_scan.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    auto t = gyrod::parse_scan_type(text);
    if (t.ok()) {
        auto again = gyrod::parse_scan_type(gyrod::format_scan_type(*t));
        if (!again.ok() || !(*again == *t)) std::abort();
        std::vector<uint8_t> buf(t->bytes());
        std::memcpy(buf.data(), data, std::min(size, buf.size()));
        for (unsigned k = 0; k < t->repeat; ++k) {
            const int64_t v = gyrod::decode_scan_element(buf.data(), *t, k);
            if (v < gyrod::scan_type_min(*t) || v > gyrod::scan_type_max(*t)) std::abort();
        }
    }
    auto m = gyrod::parse_mount_matrix(text);
    if (m.ok() && !m->allFinite()) std::abort();
    // sampling_frequency_available: any accepted text gives a positive, finite rate.
    for (double want : {1.0, 100.0, 1e6}) {
        auto r = gyrod::nearest_available_rate(text, want);
        if (r.ok() && !(std::isfinite(*r) && *r > 0)) std::abort();
    }
    return 0;
}
