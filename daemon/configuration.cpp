#include "daemon/configuration.h"

#include <algorithm>
#include <cerrno>

#include "daemon/device.h"

namespace gyrod {

Result<CheckedConfiguration> check_configuration(const DaemonOptions& options,
                                                 const std::vector<std::string>& running_ids) {
    CheckedConfiguration c;
    for (const std::string& uri : options.sources) {
        auto src = make_source(uri);
        if (!src.ok()) return src.error();
        const std::string id = normalize_device_id((*src)->device_id());
        if (std::find(c.source_ids.begin(), c.source_ids.end(), id) != c.source_ids.end())
            return make_error(EINVAL, "two sources have the same device id " + id);
        c.source_ids.push_back(id);
        c.sources.push_back(std::move(*src));
    }
    for (const std::string& text : options.virtuals) {
        auto spec = parse_virtual_spec(text);
        if (!spec.ok()) return spec.error();
        if (std::find(c.source_ids.begin(), c.source_ids.end(), spec->name) != c.source_ids.end())
            return make_error(EINVAL, "virtual device " + spec->name + ": a device has that id");
        for (const auto& v : c.virtuals)
            if (v.name == spec->name) return make_error(EINVAL, "two virtual devices are called " + spec->name);
        const auto known = [&](const std::string& m) {
            return std::find(c.source_ids.begin(), c.source_ids.end(), m) != c.source_ids.end() ||
                   std::find(running_ids.begin(), running_ids.end(), m) != running_ids.end();
        };
        for (const std::string& m : spec->members)
            if (!known(m)) {
                std::string ids;
                for (const auto& id : c.source_ids) ids += (ids.empty() ? "" : ", ") + id;
                return make_error(EINVAL,
                                  "virtual device " + spec->name + ": no device " + m + " (the devices: " + ids + ")");
            }
        c.virtuals.push_back(std::move(*spec));
    }
    return c;
}

}  // namespace gyrod
