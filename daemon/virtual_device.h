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

struct VirtualDevice {
    VirtualDevice(int index, VirtualSpec spec, const ArrayOptions& options);

    int index;
    VirtualSpec spec;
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
};

}  // namespace gyrod
