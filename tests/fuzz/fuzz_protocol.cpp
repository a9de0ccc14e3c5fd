// Client request lines: never a crash, and either a request or an error text.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "daemon/protocol.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    auto r = gyrod::parse_request(std::string_view(reinterpret_cast<const char*>(data), size));
    if (!r && r.error().message.empty()) std::abort();
    return 0;
}
