// Weight files for the offline tools and tests: read and parsed, or
// serialized and written atomically. (gyrod reads its weights itself.)
#pragma once
#include <string>

#include "model/cnn.h"

namespace gyrod {

Result<CnnModel> load_weights(const std::string& path);
Status save_weights(const std::string& path, const CnnModel& model);

}  // namespace gyrod
