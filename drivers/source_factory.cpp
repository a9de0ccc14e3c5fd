#include <cerrno>

#include "drivers/file_source.h"
#include "drivers/iio_source.h"
#include "drivers/mounted_source.h"
#include "drivers/phone_source.h"
#include "drivers/sim_source.h"
#include "drivers/source.h"
#include "drivers/source_uri.h"

namespace gyrod {

namespace {
Result<std::unique_ptr<Source>> make_file(SourceUri& uri) {
    if (uri.path().empty()) return uri.error("file: needs a path");
    double speed = 1;
    bool loop = false;
    std::string units, base = uri.path();
    if (auto slash = base.rfind('/'); slash != std::string::npos) base = base.substr(slash + 1);
    std::string device = "file-" + base;
    uri.take("speed", speed, 0, 1000);
    uri.take("loop", loop);
    uri.take("units", units);
    uri.take("device", device);
    if (auto st = uri.finish(); !st.ok()) return st.error();
    CsvImportOptions imp;
    if (units == "rad/s")
        imp.gyro_unit_rad_per_unit = 1.0;
    else if (units == "deg/s")
        imp.gyro_unit_rad_per_unit = kDegToRad;
    else if (!units.empty())
        return uri.error("units='" + units + "' (want rad/s or deg/s)");
    return std::unique_ptr<Source>(std::make_unique<FileSource>(uri.path(), speed, loop, imp, device, uri.text()));
}

Result<std::unique_ptr<Source>> make_unmounted(SourceUri& uri) {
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
    return uri.error("unknown scheme '" + uri.scheme() +
                     ":' (known: sim:, file:, iio:, serial:, udp:, tcp:, tcp-listen:)");
}
}  // namespace

Result<std::unique_ptr<Source>> make_source(std::string_view text) {
    auto parsed = SourceUri::parse(text);
    if (!parsed.ok()) return parsed.error();
    SourceUri& uri = *parsed;
    if (uri.scheme() == "iio") return make_unmounted(uri);  // IIO applies mount= over the kernel's matrix
    auto mount = take_mount(uri);
    if (!mount.ok()) return mount.error();
    auto source = make_unmounted(uri);
    if (!source.ok() || !*mount) return source;
    return std::unique_ptr<Source>(std::make_unique<MountedSource>(std::move(*source), **mount));
}

}  // namespace gyrod
