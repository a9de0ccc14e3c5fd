#include <algorithm>
#include <cctype>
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

Result<std::unique_ptr<Source>> make_sim(SourceUri& uri) {
    SimPacing pacing;
    auto cfg = sim_config_from_uri(uri, &pacing);
    if (!cfg.ok()) return cfg.error();
    return std::unique_ptr<Source>(std::make_unique<SimSource>(*cfg, pacing, uri.text()));
}

Result<std::unique_ptr<Source>> make_iio(SourceUri& uri) {
    auto o = iio_options_from_uri(uri);
    if (!o.ok()) return o.error();
    return std::unique_ptr<Source>(std::make_unique<IioSource>(std::move(*o), uri.text()));
}

Result<std::unique_ptr<Source>> make_phone(SourceUri& uri) {
    auto o = phone_options_from_uri(uri);
    if (!o.ok()) return o.error();
    return std::unique_ptr<Source>(std::make_unique<PhoneSource>(std::move(*o), uri.text()));
}

// One registration per scheme: the factory, the error for an unknown one,
// --help's list and the docs test all read it.
struct Scheme {
    SchemeInfo info;
    Result<std::unique_ptr<Source>> (*make)(SourceUri&);
};
const Scheme kSchemes[] = {
    {{"sim", "simulated gyro (docs/sim.md)", true}, make_sim},
    {{"file", "replay of a recording", true}, make_file},
    {{"iio", "Linux IIO gyro through libiio (docs/iio.md)", false}, make_iio},
    {{"serial", "phone stream over a tty (docs/phone.md)", true}, make_phone},
    {{"udp", "phone stream over UDP", true}, make_phone},
    {{"tcp", "phone stream, gyrod connects", true}, make_phone},
    {{"tcp-listen", "phone stream, the phone connects", true}, make_phone},
};

// frame=NAME, on any scheme: what clients put in a message's frame_id.
Result<std::string> take_frame(SourceUri& uri) {
    std::string frame;
    uri.take("frame", frame);
    const bool ok =
        frame.size() <= kMaxFrameBytes && std::all_of(frame.begin(), frame.end(), [](char c) {
            return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.' || c == '/';
        });
    if (!ok)
        return uri.error("frame= must be at most " + std::to_string(kMaxFrameBytes) +
                         " letters, digits, '_', '-', '.' or '/' (a frame_id such as imu_link)");
    return frame;
}

const Scheme* find_scheme(const std::string& name) {
    for (const Scheme& s : kSchemes)
        if (s.info.name == name) return &s;
    return nullptr;
}
}  // namespace

std::vector<SchemeInfo> source_schemes() {
    std::vector<SchemeInfo> out;
    for (const Scheme& s : kSchemes) out.push_back(s.info);
    return out;
}

std::string source_scheme_list() {
    std::string out;
    for (const Scheme& s : kSchemes) out += (out.empty() ? "" : ", ") + std::string(s.info.name) + ":";
    return out;
}

Result<std::unique_ptr<Source>> make_source(std::string_view text) {
    auto parsed = SourceUri::parse(text);
    if (!parsed.ok()) return parsed.error();
    SourceUri& uri = *parsed;
    const Scheme* scheme = find_scheme(uri.scheme());
    if (!scheme) return uri.error("unknown scheme '" + uri.scheme() + ":' (known: " + source_scheme_list() + ")");
    auto frame = take_frame(uri);
    if (!frame.ok()) return frame.error();
    Result<std::unique_ptr<Source>> source = make_error(EINVAL, "");
    if (!scheme->info.mounted) {
        source = scheme->make(uri);  // IIO applies mount= over the kernel's matrix
    } else {
        auto mount = take_mount(uri);
        if (!mount.ok()) return mount.error();
        source = scheme->make(uri);
        if (source.ok() && *mount)
            source = std::unique_ptr<Source>(std::make_unique<MountedSource>(std::move(*source), **mount));
    }
    if (source.ok()) (*source)->set_frame(std::move(*frame));
    return source;
}

}  // namespace gyrod
