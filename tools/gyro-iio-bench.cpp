// gyro-iio-bench: IIO scan decoding throughput (scans/s) for several layouts,
// against a plain memcpy of the same buffer measured in the same run.
// Prints numbers; asserts nothing.
#include <gyrod/version.h>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <vector>

#include "drivers/iio_scan.h"
#include "model/base/rng.h"
#include "tools/command_line.h"

namespace {
using Clock = std::chrono::steady_clock;

double best_rate(int reps, size_t scans, const auto& fn) {
    double best = 0;
    for (int r = 0; r < reps; ++r) {
        const auto t0 = Clock::now();
        fn();
        const double s = std::chrono::duration<double>(Clock::now() - t0).count();
        best = std::max(best, double(scans) / s);
    }
    return best;
}
}  // namespace

int main(int argc, char** argv) {
    gyrod::cli::App app{"gyro-iio-bench - IIO scan decoding against memcpy"};
    app.set_version_flag("--version", std::string("gyro-iio-bench ") + GYROD_VERSION_FULL);
    size_t scans = 200000;
    int reps = 7;
    app.add_option("--scans", scans, "scans per pass")->capture_default_str();
    app.add_option("--reps", reps, "passes; the best is reported")->capture_default_str();
    if (const gyrod::cli::Parsed parsed = app.parse(argc, argv); parsed.stop) return parsed.exit_code;

    std::printf("%-18s %14s %14s %8s\n", "gyro layout", "decode scans/s", "memcpy scans/s", "ratio");
    for (const char* gyro : {"le:s16/16>>0", "be:s16/16>>0", "le:s32/32>>0", "le:s12/16>>4", "le:s16/16X2>>0"}) {
        // bmi160-like: accel x y z, anglvel x y z, timestamp.
        std::vector<gyrod::ScanType> types(3, *gyrod::parse_scan_type("le:s16/16>>0"));
        for (int a = 0; a < 3; ++a) types.push_back(*gyrod::parse_scan_type(gyro));
        types.push_back(*gyrod::parse_scan_type("le:s64/64>>0"));
        const gyrod::ScanLayout layout = gyrod::compute_scan_layout(types);
        std::vector<uint8_t> buf(scans * layout.scan_bytes), copy(buf.size());
        gyrod::Rng rng(1);
        for (auto& b : buf) b = uint8_t(rng.next_u64());
        std::vector<gyrod::ChannelConversion> conv;
        for (size_t c = 0; c < 6; ++c) conv.push_back({types[c], layout.offsets[c], 2.66e-4, 0});
        gyrod::Mat3 mount;
        mount << 0, 1, 0, -1, 0, 0, 0, 0, 1;
        std::vector<gyrod::Vec3> gyro_out(scans), accel_out(scans);
        std::vector<int64_t> t_out(scans);
        const double decode = best_rate(reps, scans, [&] {
            for (size_t i = 0; i < scans; ++i) {
                const uint8_t* p = buf.data() + i * layout.scan_bytes;
                accel_out[i] = mount * gyrod::Vec3(convert_channel(p, conv[0]), convert_channel(p, conv[1]),
                                                   convert_channel(p, conv[2]));
                gyro_out[i] = mount * gyrod::Vec3(convert_channel(p, conv[3]), convert_channel(p, conv[4]),
                                                  convert_channel(p, conv[5]));
                t_out[i] = gyrod::decode_scan_element(p + layout.offsets[6], types[6]);
            }
        });
        const double memcpy_rate = best_rate(reps, scans, [&] { std::memcpy(copy.data(), buf.data(), buf.size()); });
        double sink = 0;
        for (size_t i = 0; i < scans; i += 997) sink += gyro_out[i].x() + double(t_out[i] & 1) + copy[i];
        std::printf("%-18s %14.3g %14.3g %8.3f%s\n", gyro, decode, memcpy_rate, decode / memcpy_rate,
                    sink == 1.5 ? " " : "");
    }
    return 0;
}
