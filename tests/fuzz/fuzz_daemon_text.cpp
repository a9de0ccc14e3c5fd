// Any bytes through every path that builds text from input: a config file, a
// source URI (its device id and the URI itself in STATUS), a request and a
// source's error message. Each reply must be valid JSON, a RATE record must
// fit its slot, and nothing may throw. Input: config \0 URI \0 request.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "daemon/config.h"
#include "daemon/configuration.h"
#include "daemon/device.h"
#include "daemon/protocol.h"
#include "daemon/record_queue.h"
#include "daemon/state_store.h"

namespace {
void must_be_json(const std::string& line) {
    if (line.empty() || line.back() != '\n') std::abort();
    if (nlohmann::json::parse(line, nullptr, false).is_discarded()) std::abort();
}

std::string_view take_part(std::string_view& rest) {
    const size_t z = rest.find('\0');
    const std::string_view part = rest.substr(0, z);
    rest = z == std::string_view::npos ? std::string_view() : rest.substr(z + 1);
    return part;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    std::string_view rest(reinterpret_cast<const char*>(data), size);
    const std::string_view config = take_part(rest), uri = take_part(rest), request = rest;
    using namespace gyrod;

    std::vector<std::string> words;
    if (auto st = parse_config_text(config, "gyrod.conf", words); !st.ok())
        must_be_json(error_line(st.error().message));

    DaemonOptions options;
    options.sources = {std::string(uri)};
    auto checked = check_configuration(options);
    if (!checked.ok()) {
        must_be_json(error_line(checked.error().message));
    } else {
        Device d(0, std::string(uri), std::move(checked->sources[0]));
        if (d.id.size() > 4 * kMaxDeviceIdJsonBytes || json_quote(d.id).size() > kMaxDeviceIdJsonBytes) std::abort();
        DaemonStatus status;
        DeviceStatus ds;
        ds.summary = {d.id, d.uri, 0.0, 0, d.frame()};
        ds.health.last_error = std::string(request);
        status.devices.push_back(ds);
        must_be_json(status_line(status));
        must_be_json(device_line(d.id, "no-data", request));
        char slot[kRecordBytes];
        RateInput in;
        in.device_json = d.id_json;
        in.frame_json = d.frame_json;
        in.seq = ~0ull;
        in.t_ns = INT64_MIN;
        in.raw_rad_s = in.accel_m_s2 = Vec3::Constant(-1.234567891e-300);
        in.has_accel = in.has_temp = true;
        in.temp_c = -1.234567891e-300;
        const RateRecord rec = make_rate_record(in, {});
        const size_t n = format_rate_prefix(slot, kRecordBytes - 48, rec, true);
        if (n == 0) std::abort();  // a record that does not fit would be lost
        must_be_json(std::string(slot, finish_rate_line(slot, n, kRecordBytes, true, ~0ull)));
        if (state_file_name(d.id).size() > 200) std::abort();
    }

    auto req = parse_request(request);
    if (!req.ok()) {
        must_be_json(error_line(req.error().message));
    } else if (req->cmd == Command::Import) {
        if (auto s = parse_state_import(req->state_json, 0.2); !s.ok()) must_be_json(error_line(s.error().message));
    }
    must_be_json(error_line(request));
    return 0;
}
