#include "daemon/virtual_device.h"

#include <algorithm>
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

VirtualDevice::VirtualDevice(int index_, VirtualSpec spec_, const ArrayOptions& options_)
    : index(index_),
      spec(std::move(spec_)),
      options(options_),
      id(spec.name),
      id_json(json_quote(spec.name)),
      log("daemon", spec.name),
      vote(spec.members.size(), options_.motion_hold_s, options_.motion_votes) {}

void link_virtual_devices(std::vector<std::unique_ptr<Device>>& devices,
                          std::vector<std::unique_ptr<VirtualDevice>>& virtuals) {
    for (auto& d : devices) d->arrays.clear();
    for (auto& v : virtuals) {
        v->members.assign(v->spec.members.size(), nullptr);
        for (size_t k = 0; k < v->spec.members.size(); ++k)
            for (auto& d : devices)
                if (d->configured_id == v->spec.members[k] || d->id == v->spec.members[k]) {
                    v->members[k] = d.get();
                    d->arrays.emplace_back(v.get(), k);
                    break;
                }
    }
}

void apply_array_veto(Device& d) {
    bool veto = false;
    for (auto& [v, member] : d.arrays) veto = veto || v->moving;
    if (d.cal) d.cal->set_motion_veto(veto);
}

void reload_virtual_devices(VirtualSet set, std::vector<VirtualSpec> specs, const ArrayOptions& options,
                            ReloadReport& report) {
    auto& virtuals = set.virtuals;
    for (auto it = virtuals.begin(); it != virtuals.end();) {
        VirtualDevice& v = **it;
        const auto same =
            std::find_if(specs.begin(), specs.end(), [&v](const VirtualSpec& s) { return s.name == v.id; });
        if (same != specs.end() && same->text == v.spec.text && v.options.fault_sigmas == options.fault_sigmas) {
            report.unchanged.push_back(v.id);
            specs.erase(same);
            ++it;
            continue;
        }
        const bool restarted = same != specs.end();
        set.server.notify_watchers(
            v.index, device_line(v.id, "no-data", restarted ? "restarted by a reload" : "removed by a reload"));
        if (!restarted) {
            report.removed.push_back(v.id);
            set.server.set_device(v.index, "");
            it = virtuals.erase(it);
            continue;
        }
        const int index = v.index;
        *it = std::make_unique<VirtualDevice>(index, std::move(*same), options);
        specs.erase(same);
        (*it)->log.info("virtual device over %zu members, restarted by a reload", (*it)->spec.members.size());
        report.restarted.push_back((*it)->id);
        ++it;
    }
    for (VirtualSpec& spec : specs) {
        virtuals.push_back(std::make_unique<VirtualDevice>(set.next_index++, std::move(spec), options));
        VirtualDevice& v = *virtuals.back();
        v.log.info("virtual device over %zu members, added by a reload", v.spec.members.size());
        set.server.set_device(v.index, v.id);
        report.added.push_back(v.id);
    }
    link_virtual_devices(set.devices, virtuals);
    for (auto& d : set.devices) apply_array_veto(*d);
}

bool VirtualDevice::start_fusion() {
    double grid_hz = 0;  // the slowest member's rate
    for (Device* m : members)
        if (m && m->source && m->source->rate_hz() > 0)
            grid_hz = grid_hz == 0 ? m->source->rate_hz() : std::min(grid_hz, m->source->rate_hz());
    if (grid_hz <= 0) return false;
    ArrayOptions o = options;
    o.auto_weights = spec.auto_weights;
    fusion = std::make_unique<ArrayFusion>(o, members.size(), grid_hz);
    log.info("fusing %zu members at %.1f Hz (%s weights)", members.size(), grid_hz,
             o.auto_weights ? "inverse-variance" : "equal");
    return true;
}

// Fixed storage: nothing allocates.
void VirtualDevice::on_member_sample(size_t member, const Sample& s, const BiasEstimate& e, const StillDecision& own,
                                     int64_t arrival_ns, Server& server) {
    vote.set_member(member, own.ready && !own.own_still, s.t_ns);
    if (fusion || start_fusion()) {
        ArrayMemberInput in;
        in.t_ns = s.t_ns;
        in.raw_rad_s = s.gyro_rad_s;
        in.bias_rad_s = e.bias_rad_s;
        in.corrected_rad_s = s.gyro_rad_s - e.bias_rad_s;
        in.sigma_rad_s = e.sigma_rad_s;
        if (Device* m = members[member]; m && m->cal) in.sigma_floor_rad_s = m->cal->sigma_floor_rad_s();
        fusion->add(member, in, arrival_ns);
        ArraySample out;
        while (fusion->next(out, arrival_ns)) {
            last = out;
            ++samples;
            const CalState next_state = array_state();
            if (next_state != state)
                log.info("%.*s -> %.*s (bias [%.6f %.6f %.6f] rad/s, sigma %.2g, %zu of %zu members)",
                         int(to_string(state).size()), to_string(state).data(), int(to_string(next_state).size()),
                         to_string(next_state).data(), out.bias_rad_s.x(), out.bias_rad_s.y(), out.bias_rad_s.z(),
                         out.sigma_rad_s.maxCoeff(), out.contributors, members.size());
            state = next_state;
            RateInput rate;
            rate.device_json = rate.frame_json = id_json;
            rate.seq = ++seq;
            rate.t_ns = out.t_ns;
            rate.raw_rad_s = out.raw_rad_s;
            rate.noise_rad_s = out.noise_rad_s;
            // The array's own bias and sigma: no BiasEstimate (and its settling profile) per sample.
            server.publish(index, make_rate_record(rate, out.bias_rad_s, out.sigma_rad_s, state));
        }
        log_health_changes();
    }
    if (vote.moving(s.t_ns) != moving) {
        moving = !moving;
        log.debug("array %s: the members' motion veto %s", moving ? "moves" : "is still", moving ? "on" : "off");
        for (Device* m : members)
            if (m) apply_array_veto(*m);
    }
}

void VirtualDevice::log_health_changes() {
    for (size_t k; fusion->take_health_change(k);) {
        const ArrayMemberState& m = fusion->member(k);
        vote.set_voting(k, m.health == MemberHealth::Healthy);  // members out of the array have no vote
        const std::string& who = spec.members[k];
        if (m.health == MemberHealth::Healthy)
            log.notice("member %s taken back: it agrees with the others again", who.c_str());
        else if (m.health == MemberHealth::NoData)
            log.warn("member %s excluded: no data; %zu of %zu serve", who.c_str(), fusion->healthy(), members.size());
        else
            log.warn("member %s excluded: it disagrees with the others by %.1f sigma; %zu of %zu serve", who.c_str(),
                     m.disagreement_sigmas, fusion->healthy(), members.size());
    }
}

DeviceSummary VirtualDevice::summary() const {
    return {id, "virtual:" + spec.text, fusion ? fusion->grid_rate_hz() : 0.0, index, id};
}

DeviceStatus VirtualDevice::status() const {
    DeviceStatus ds;
    ds.summary = summary();
    ds.estimate = estimate();
    ds.state = fusion && fusion->healthy() > 0 ? to_string(state) : std::string_view("no-data");
    ds.has_estimate = fusion && fusion->healthy() > 0;
    ds.samples = samples;
    ds.health.connected = fusion && fusion->healthy() > 0;
    for (size_t k = 0; k < spec.members.size(); ++k) {
        ArrayMemberStatus m;
        m.device = members[k] ? members[k]->id : spec.members[k];
        m.health = "no-data";
        if (fusion) {
            const ArrayMemberState& st = fusion->member(k);
            m.health = to_string(st.health);
            m.weight = st.weight;
            m.noise_rad_s = st.noise_rad_s;
            m.disagreement_sigmas = st.disagreement_sigmas;
            m.exclusions = st.exclusions;
            if (st.excluded_at_ns != 0) m.excluded_at_s = double(st.excluded_at_ns - fusion->origin_ns()) * 1e-9;
        }
        ds.members.push_back(std::move(m));
    }
    return ds;
}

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
