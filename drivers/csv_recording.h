// Recordings on disk: the phyphox gyroscope export (',', tab or ';' separator,
// '.' or ',' decimal mark), the Xsens DOT export, and generic CSVs whose
// headers name gyro columns and units ("Gyroscope X (deg/s)", "gyro_x (rad/s)").
// Non-finite rows and the all-zero first row are skipped and counted.
#pragma once
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "model/base/result.h"
#include "model/types.h"

namespace gyrod {

struct ImportReport {
    size_t data_rows = 0;  // rows after the header
    size_t kept = 0;
    size_t skipped_nonfinite = 0;       // NaN / Inf anywhere in a used column
    size_t skipped_zero_start = 0;      // the all-zero first row (start-up artefact)
    size_t skipped_malformed = 0;       // too few fields or unparsable numbers
    size_t skipped_time = 0;            // time back or jumping ahead (the shared time policy)
    std::vector<std::string> warnings;  // human-readable, with line numbers
};

struct Recording {
    std::string format;                      // "phyphox", "xsens-dot", "generic"
    std::vector<ImuSample> samples;          // t_ns from the file's time column (t0 kept)
    std::vector<Vec3> true_bias_rad_s;       // present only in gyro-sim exports
    std::vector<unsigned char> true_moving;  // likewise
    double rate_hz = 0;                      // from the median time step
    ImportReport report;
};

struct CsvImportOptions {
    std::optional<double> gyro_unit_rad_per_unit;  // overrides the header (e.g. deg/s = pi/180)
};

// Larger files are refused before they are read: a recording is read whole.
constexpr size_t kMaxRecordingBytes = size_t(256) << 20;
constexpr size_t kMaxRecordingRows = size_t(1) << 22;  // about 4.2 million (5.8 h at 200 Hz)

Result<Recording> parse_csv_recording(std::string_view text, const CsvImportOptions& options = {});
Result<Recording> read_csv_recording(const std::string& path, const CsvImportOptions& options = {});

// Writes t_s, gyro, accel, temp and (if given) true bias and motion columns.
Status write_csv_recording(const std::string& path, const std::vector<ImuSample>& samples,
                           const std::vector<Vec3>* true_bias, const std::vector<unsigned char>* moving);

}  // namespace gyrod
