#include <cerrno>

#include "drivers/file_source.h"
#include "drivers/iio_source.h"
#include "drivers/phone_source.h"
#include "drivers/sim_source.h"
#include "drivers/source.h"
#include "drivers/source_uri.h"

namespace gyrod {

namespace {
Result<std::unique_ptr<Source>> make_file(SourceUri& uri) {
    if (uri.path().empty()) return make_error(EINVAL, "source '" + uri.text() + "': file: needs a path");
    auto speed = uri.get_double("speed", 1, 0, 1000);
    if (!speed.ok()) return speed.error();
    auto loop = uri.get_int("loop", 0, 0, 1);
    if (!loop.ok()) return loop.error();
    auto units = uri.get_string("units", "");
    if (!units.ok()) return units.error();
    CsvImportOptions imp;
    if (*units == "rad/s") imp.gyro_unit_rad_per_unit = 1.0;
    else if (*units == "deg/s") imp.gyro_unit_rad_per_unit = kDegToRad;
    else if (!units->empty())
        return make_error(EINVAL, "source '" + uri.text() + "': units='" + *units + "' (want rad/s or deg/s)");
    std::string base = uri.path();
    if (auto slash = base.rfind('/'); slash != std::string::npos) base = base.substr(slash + 1);
    auto device = uri.get_string("device", "file-" + base);
    if (!device.ok()) return device.error();
    if (auto st = uri.finish(); !st.ok()) return st.error();
    if (!uri.positional().empty())
        return make_error(EINVAL, "source '" + uri.text() + "': unexpected '" + uri.positional()[0] + "'");
    return std::unique_ptr<Source>(
        std::make_unique<FileSource>(uri.path(), *speed, *loop != 0, imp, *device, uri.text()));
}
}  // namespace

Result<std::unique_ptr<Source>> make_source(std::string_view text) {
    auto parsed = SourceUri::parse(text);
    if (!parsed.ok()) return parsed.error();
    SourceUri& uri = *parsed;
    if (uri.scheme() == "sim") {
        SimPacing pacing;
        auto cfg = sim_config_from_uri(uri, &pacing);
        if (!cfg.ok()) return cfg.error();
        return std::unique_ptr<Source>(std::make_unique<SimSource>(*cfg, pacing, uri.text()));
    }
    if (uri.scheme() == "file") return make_file(uri);
    if (uri.scheme() == "iio") {
        auto o = iio_options_from_uri(uri);
        if (!o.ok()) return o.error();
        return std::unique_ptr<Source>(std::make_unique<IioSource>(std::move(*o), uri.text()));
    }
    if (uri.scheme() == "serial" || uri.scheme() == "udp" || uri.scheme() == "tcp" || uri.scheme() == "tcp-listen") {
        auto o = phone_options_from_uri(uri);
        if (!o.ok()) return o.error();
        return std::unique_ptr<Source>(std::make_unique<PhoneSource>(std::move(*o), uri.text()));
    }
    return make_error(EINVAL, "source '" + std::string(text) + "': unknown scheme '" + uri.scheme() +
                                  ":' (known: sim:, file:, iio:, serial:, udp:, tcp:, tcp-listen:)");
}

}  // namespace gyrod
