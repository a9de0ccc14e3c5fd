// State files: garbage never crashes the parser, and whatever parses
// serialises and parses back to the same device.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "daemon/state_store.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    auto s = gyrod::parse_state(std::string_view(reinterpret_cast<const char*>(data), size));
    if (s.ok()) {
        auto again = gyrod::parse_state(gyrod::serialize_state(*s));
        if (!again.ok() || again->device_id != s->device_id) std::abort();
    }
    return 0;
}
