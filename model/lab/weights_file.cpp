#include "model/lab/weights_file.h"

#include "model/base/file.h"

namespace gyrod {

Result<CnnModel> load_weights(const std::string& path) {
    auto text = read_file(path, kMaxWeightFileBytes, "weight file");
    if (!text.ok()) return text.error();
    return CnnModel::parse(*text, path);
}

Status save_weights(const std::string& path, const CnnModel& model) {
    return write_file_atomic(path, model.serialize(), 0644);
}

}  // namespace gyrod
