#include "daemon/virtual_device.h"

#include <cerrno>

#include "daemon/protocol.h"
#include "model/base/json.h"
#include "model/base/text.h"

namespace gyrod {

Result<VirtualSpec> parse_virtual_spec(std::string_view text) {
    VirtualSpec v;
    v.text = std::string(text);
    const size_t eq = text.find('=');
    if (eq == std::string_view::npos || eq == 0)
        return make_error(EINVAL, "virtual device '" + v.text + "': expected NAME=dev1,dev2,...");
    v.name = std::string(trim(text.substr(0, eq), " \t"));
    for (char c : v.name)
        if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.'))
            return make_error(EINVAL, "virtual device name '" + v.name + "': letters, digits, '-', '_' and '.' only");
    std::string_view rest = text.substr(eq + 1);
    while (!rest.empty()) {
        const size_t comma = rest.find(',');
        const std::string item(trim(rest.substr(0, comma), " \t"));
        rest = comma == std::string_view::npos ? std::string_view() : rest.substr(comma + 1);
        if (item.rfind("weights=", 0) == 0) {
            if (item == "weights=auto")
                v.auto_weights = true;
            else if (item == "weights=equal")
                v.auto_weights = false;
            else
                return make_error(EINVAL, "virtual device " + v.name + ": weights=auto or weights=equal");
            continue;
        }
        if (item.empty()) return make_error(EINVAL, "virtual device " + v.name + ": an empty member");
        for (const auto& m : v.members)
            if (m == item) return make_error(EINVAL, "virtual device " + v.name + ": member " + item + " twice");
        v.members.push_back(item);
    }
    if (v.members.size() < 2 || v.members.size() > kMaxArrayMembers)
        return make_error(EINVAL, "virtual device " + v.name + ": 2 to " + std::to_string(kMaxArrayMembers) +
                                      " members, not " + std::to_string(v.members.size()));
    return v;
}

VirtualDevice::VirtualDevice(int index_, VirtualSpec spec_, const ArrayOptions& options)
    : index(index_),
      spec(std::move(spec_)),
      id(spec.name),
      id_json(json_quote(spec.name)),
      log("daemon", spec.name),
      vote(spec.members.size(), options.motion_hold_s, options.motion_votes) {}

CalState VirtualDevice::array_state() const {
    if (!fusion) return CalState::Prior;
    bool any = false, all_calibrated = true;
    CalState first = CalState::Prior, held_back = CalState::Prior;
    for (size_t i = 0; i < members.size(); ++i) {
        // A member a reload removed is unlinked (nullptr) before the fusion sees it go.
        if (fusion->member(i).health != MemberHealth::Healthy || !members[i] || !members[i]->cal) continue;
        const CalState m = members[i]->cal->estimate().state;
        if (!any) first = m;
        any = true;
        if (!is_calibrated(m) && all_calibrated) {
            all_calibrated = false;
            held_back = m;
        }
    }
    return !any ? CalState::Prior : all_calibrated ? first : held_back;
}

BiasEstimate VirtualDevice::estimate() const {
    BiasEstimate e;
    e.bias_rad_s = last.bias_rad_s;
    e.sigma_rad_s = last.sigma_rad_s;
    e.state = state;
    e.method = BiasMethod::Fused;
    bool still = fusion != nullptr;
    for (size_t i = 0; fusion && i < members.size(); ++i)
        if (fusion->member(i).health == MemberHealth::Healthy && members[i] && members[i]->cal)
            still = still && members[i]->cal->estimate().still;
    e.still = still;
    return e;
}

}  // namespace gyrod
