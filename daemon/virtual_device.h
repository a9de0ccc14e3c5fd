// A virtual device: one gyro served from several member devices of the same
// platform (docs/arrays.md). Members are served on their own as well; the
// virtual device's records are the fusion of theirs (model/array_fusion.h),
// and it keeps no state file of its own: its members do.
#pragma once
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "daemon/device.h"
#include "daemon/protocol.h"
#include "daemon/server.h"
#include "model/array_fusion.h"
#include "model/base/log.h"
#include "model/base/result.h"

namespace gyrod {

// --virtual NAME=dev1,dev2,...[,weights=auto|equal]
struct VirtualSpec {
    std::string name;
    std::vector<std::string> members;  // device ids, as DEVICES lists them
    bool auto_weights = true;
    std::string text;  // as given, for DEVICES' "source"
};
Result<VirtualSpec> parse_virtual_spec(std::string_view text);

// Everything about arrays lives here: linking members, the array's one
// still decision and its veto on the members, fusing their samples and
// serving the result, and the array's status.
struct VirtualDevice {
    VirtualDevice(int index, VirtualSpec spec, const ArrayOptions& options);

    // A member's sample: its vote on the array's stillness, then into the
    // fusion; the grid samples it completes go to `server`. Allocates nothing.
    void on_member_sample(size_t member, const Sample& s, const BiasEstimate& e, const StillDecision& own,
                          int64_t arrival_ns, Server& server);
    DeviceStatus status() const;
    DeviceSummary summary() const;

    int index;
    VirtualSpec spec;
    ArrayOptions options;
    std::string id, id_json;
    Logger log;
    std::vector<Device*> members;         // resolved at setup, in spec order
    std::unique_ptr<ArrayFusion> fusion;  // from the first member sample, at the slowest member's rate
    ArrayStillVote vote;                  // the array's one still decision, from the members' own
    bool moving = false;                  // the vote's newest outcome, a veto on every member
    uint64_t seq = 0, samples = 0;
    ArraySample last{};
    CalState state = CalState::Prior;

    // The array's state: a healthy member not calibrated yet holds it back.
    CalState array_state() const;
    BiasEstimate estimate() const;

private:
    bool start_fusion();  // at the first member sample, on the slowest member's rate
    void log_health_changes();
};

// Members by id, at setup and again after a reload replaced or removed
// devices: a member that is gone is nullptr, and its device's back links go.
void link_virtual_devices(std::vector<std::unique_ptr<Device>>& devices,
                          std::vector<std::unique_ptr<VirtualDevice>>& virtuals);
// A device is vetoed while any array it belongs to moves.
void apply_array_veto(Device& d);

// What a reload changes the virtual devices in: the daemon's lists, its
// server, and the next free device index.
struct VirtualSet {
    std::vector<std::unique_ptr<VirtualDevice>>& virtuals;
    std::vector<std::unique_ptr<Device>>& devices;
    Server& server;
    int& next_index;
};
// A reload's virtual devices: one whose line and fault threshold stay keeps
// its fusion, clients and sequence; a changed one starts over under its
// index; the rest come and go, their watchers told. Members are linked
// again whatever changed, so none is left dangling.
void reload_virtual_devices(VirtualSet set, std::vector<VirtualSpec> specs, const ArrayOptions& options,
                            ReloadReport& report);

}  // namespace gyrod
