// A configuration checked as a whole, by one function for startup and reload
// alike, so that a reload refuses exactly what a start refuses: every source
// URI parses, no two sources name one device, and every virtual device has a
// name of its own and is made of configured devices.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "daemon/options.h"
#include "daemon/virtual_device.h"
#include "drivers/source.h"
#include "model/base/result.h"

namespace gyrod {

struct CheckedConfiguration {
    std::vector<std::unique_ptr<Source>> sources;  // in the order of options.sources, not opened
    std::vector<std::string> source_ids;           // each source's device id (normalize_device_id)
    std::vector<VirtualSpec> virtuals;
};

// `running_ids`: at a reload, the ids that running devices kept from the
// configuration learned at their first sample (an IIO label), which a
// virtual device may name as DEVICES lists them.
Result<CheckedConfiguration> check_configuration(const DaemonOptions& options,
                                                 const std::vector<std::string>& running_ids = {});

}  // namespace gyrod
