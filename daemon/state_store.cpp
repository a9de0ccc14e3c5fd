#include "daemon/state_store.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>

#include "model/base/crc32.h"
#include "model/base/file.h"
#include "model/base/json.h"
#include "model/base/log.h"
#include "model/base/rng.h"
#include "model/base/text.h"

namespace gyrod {

using nlohmann::json;

namespace {
json vec(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }

bool get_vec3(const json& v, Vec3& out) {
    if (!v.is_array() || v.size() != 3) return false;
    for (int i = 0; i < 3; ++i) {
        if (!v[size_t(i)].is_number()) return false;
        out[i] = v[size_t(i)].get<double>();
    }
    return out.allFinite();
}

bool get_vec(const json& j, const char* key, Vec3& out) { return j.contains(key) && get_vec3(j[key], out); }

// A boot's settling profile: a bin width, and per bin an offset and its noise
// variance (0 where the bin had no data), as many of each, none beyond what
// any gyro could measure.
Status read_settling(const json& j, SettlingProfile& out) {
    constexpr double kMaxOffsetRadS = 100.0, kMaxVarRad2S2 = 1e4;
    const Error bad{EINVAL, "bad settling in a history entry"};
    if (!j.is_object() || !j.contains("bin_s") || !j["bin_s"].is_number() || !j.contains("offset_rad_s") ||
        !j["offset_rad_s"].is_array() || !j.contains("var_rad2_s2") || !j["var_rad2_s2"].is_array())
        return bad;
    const double bin_s = j["bin_s"].get<double>();
    const json &offsets = j["offset_rad_s"], &vars = j["var_rad2_s2"];
    if (!(bin_s > 0 && bin_s <= 60) || offsets.empty() || offsets.size() > size_t(kMaxSettlingBins) ||
        vars.size() != offsets.size())
        return bad;
    SettlingProfile p;
    p.bin_s = bin_s;
    p.bins = int(offsets.size());
    for (size_t k = 0; k < offsets.size(); ++k) {
        if (!get_vec3(offsets[k], p.offset_rad_s[k]) || p.offset_rad_s[k].cwiseAbs().maxCoeff() > kMaxOffsetRadS ||
            !vars[k].is_number())
            return bad;
        const double v = vars[k].get<double>();
        if (!std::isfinite(v) || v < 0 || v > kMaxVarRad2S2) return bad;
        p.var_rad2_s2[k] = v;
    }
    out = p;
    return Ok{};
}

json body(const DeviceState& s) {
    json h = json::array();
    for (const auto& b : s.history) {
        json e{{"bias_rad_s", vec(b.bias_rad_s)},
               {"sigma_rad_s", vec(b.sigma_rad_s)},
               {"unix_s", b.unix_s},
               {"still_s", b.still_s}};
        if (b.has_temp) e["temp_c"] = b.temp_c;
        if (b.has_transient) {
            e["transient_rad_s"] = vec(b.transient_rad_s);
            e["transient_sigma_rad_s"] = vec(b.transient_sigma_rad_s);
        }
        if (b.has_early_offset) e["early_offset_log_bf"] = b.early_offset_log_bf;
        if (b.settling.measured()) {
            json offsets = json::array(), vars = json::array();
            for (int k = 0; k < b.settling.bins; ++k) {
                offsets.push_back(vec(b.settling.offset_rad_s[size_t(k)]));
                vars.push_back(b.settling.var_rad2_s2[size_t(k)]);
            }
            e["settling"] = {{"bin_s", b.settling.bin_s}, {"offset_rad_s", offsets}, {"var_rad2_s2", vars}};
        }
        h.push_back(e);
    }
    json j{{"schema", kStateSchema},
           {"device", s.device_id},
           {"bias_rad_s", vec(s.bias_rad_s)},
           {"sigma_rad_s", vec(s.sigma_rad_s)},
           {"unix_s", s.unix_s},
           {"method", s.method},
           {"still_s", s.still_s},
           {"history", h},
           {"noise", {{"gyro_noise_density_rad_s_sqrt_hz", s.gyro_noise_density_rad_s_sqrt_hz}}}};
    if (s.has_temp) j["temp_c"] = s.temp_c;
    if (!s.allan.empty()) {
        json tau = json::array(), sum = json::array(), terms = json::array(), axes = json::array();
        for (int k = 0; k < kAllanLevels; ++k) {
            tau.push_back(double(1 << k));
            sum.push_back(s.allan.sum_rad2_s2[size_t(k)]);
            terms.push_back(s.allan.terms[size_t(k)]);
            const Vec3& a = s.allan.axis_sum_rad2_s2[size_t(k)];
            axes.push_back({a[0], a[1], a[2]});
        }
        j["noise"]["allan"] = {{"tau_s", tau}, {"sum_rad2_s2", sum}, {"axis_sum_rad2_s2", axes}, {"terms", terms}};
    }
    return j;
}
}  // namespace

std::string serialize_state(const DeviceState& s) {
    json j = body(s);
    char sum[16];
    std::snprintf(sum, sizeof sum, "%08x", crc32(json_text(j)));
    j["crc32"] = sum;
    return json_text(j, 1) + "\n";
}

namespace {
// An optional number: json::value() would throw on a value of another type.
double number_or(const json& j, const char* key, double fallback) {
    const auto it = j.find(key);
    return it != j.end() && it->is_number() ? it->get<double>() : fallback;
}
}  // namespace

namespace {
// Checks a state object's "crc32" against the rest (a missing one is an error
// only when required), and erases the key from j.
Status check_crc(json& j, bool required) {
    if (!j.contains("crc32")) {
        if (required) return make_error(EINVAL, "no checksum");
        return Ok{};
    }
    if (!j["crc32"].is_string()) return make_error(EINVAL, "\"crc32\" must be a string");
    const std::string stored = j["crc32"].get<std::string>();
    j.erase("crc32");
    char sum[16];
    std::snprintf(sum, sizeof sum, "%08x", crc32(json_text(j)));
    if (stored != sum) return make_error(EINVAL, "checksum mismatch (stored " + stored + ", computed " + sum + ")");
    return Ok{};
}

Result<DeviceState> state_from_json(const json& j, bool need_device);
}  // namespace

Result<DeviceState> parse_state(std::string_view text) {
    auto parsed = parse_json_strict(text);
    if (!parsed.ok()) return parsed.error();
    json& j = *parsed;
    if (!j.is_object()) return make_error(EINVAL, "not a JSON object");
    if (auto st = check_crc(j, /*required=*/true); !st.ok()) return st.error();
    return state_from_json(j, /*need_device=*/true);
}

Result<DeviceState> parse_state_import(std::string_view text, double max_abs_bias_rad_s) {
    auto parsed = parse_json_strict(text);
    if (!parsed.ok()) return with_context(parsed.error(), "the state: ");
    json& j = *parsed;
    if (!j.is_object()) return make_error(EINVAL, "the state is not a JSON object");
    if (auto st = check_crc(j, /*required=*/false); !st.ok()) return st.error();
    if (!j.contains("schema")) j["schema"] = kStateSchema;  // a hand-written provisioning file
    auto s = state_from_json(j, /*need_device=*/false);
    if (!s.ok()) return s;
    // What the calibrator would reject as a measurement is no calibration either.
    const auto plausible = [&](const Vec3& bias, const Vec3& sigma) {
        return bias.cwiseAbs().maxCoeff() <= max_abs_bias_rad_s && sigma.minCoeff() > 0 && sigma.maxCoeff() <= 1.0;
    };
    if (!plausible(s->bias_rad_s, s->sigma_rad_s))
        return make_error(EINVAL, "implausible bias or sigma (|bias| at most " + std::to_string(max_abs_bias_rad_s) +
                                      " rad/s, sigma in (0, 1] rad/s)");
    for (const BootRecord& b : s->history)
        if (!plausible(b.bias_rad_s, b.sigma_rad_s) ||
            (b.has_transient && (b.transient_rad_s.cwiseAbs().maxCoeff() > max_abs_bias_rad_s ||
                                 b.transient_sigma_rad_s.maxCoeff() > 1.0)))
            return make_error(EINVAL, "implausible history entry");
    return s;
}

std::string state_object_json(const DeviceState& s) {
    json j = body(s);
    char sum[16];
    std::snprintf(sum, sizeof sum, "%08x", crc32(json_text(j)));
    j["crc32"] = sum;
    return json_text(j);
}

namespace {
Result<DeviceState> state_from_json(const json& j, bool need_device) {
    if (!j.contains("schema") || !j["schema"].is_number_integer() || j["schema"].get<int>() != kStateSchema)
        return make_error(EINVAL, "unsupported schema (want " + std::to_string(kStateSchema) + ")");
    DeviceState s;
    if (j.contains("device") && j["device"].is_string())
        s.device_id = j["device"].get<std::string>();
    else if (need_device || j.contains("device"))
        return make_error(EINVAL, "no device id");
    if (!get_vec(j, "bias_rad_s", s.bias_rad_s) || !get_vec(j, "sigma_rad_s", s.sigma_rad_s))
        return make_error(EINVAL, "bad bias or sigma");
    s.unix_s = number_or(j, "unix_s", 0.0);
    s.method = j.contains("method") && j["method"].is_string() ? j["method"].get<std::string>() : std::string();
    s.still_s = number_or(j, "still_s", 0.0);
    if (j.contains("temp_c") && j["temp_c"].is_number()) {
        s.temp_c = j["temp_c"].get<double>();
        s.has_temp = true;
    }
    if (j.contains("noise") && j["noise"].is_object()) {
        const json& noise = j["noise"];
        s.gyro_noise_density_rad_s_sqrt_hz = number_or(noise, "gyro_noise_density_rad_s_sqrt_hz", 0.0);
        // Optional (older files have none): the still data's Allan sums at tau 1, 2, 4 ... s.
        if (noise.contains("allan")) {
            const json& a = noise["allan"];
            const auto levels = [&](const char* key) {
                return a.is_object() && a.contains(key) && a[key].is_array() && a[key].size() == size_t(kAllanLevels);
            };
            if (!levels("tau_s") || !levels("sum_rad2_s2") || !levels("terms"))
                return make_error(EINVAL, "bad allan sums in noise");
            for (int k = 0; k < kAllanLevels; ++k) {
                const json &tau = a["tau_s"][size_t(k)], &sum = a["sum_rad2_s2"][size_t(k)],
                           &terms = a["terms"][size_t(k)];
                if (!tau.is_number() || tau.get<double>() != double(1 << k) || !sum.is_number() || !terms.is_number())
                    return make_error(EINVAL, "bad allan sums in noise");
                s.allan.sum_rad2_s2[size_t(k)] = sum.get<double>();
                s.allan.terms[size_t(k)] = terms.get<double>();
            }
            // Optional: older files pooled the axes only, and each axis starts as their mean.
            if (!a.contains("axis_sum_rad2_s2")) {
                s.allan.axes_from_pooled();
            } else {
                if (!levels("axis_sum_rad2_s2")) return make_error(EINVAL, "bad allan sums in noise");
                for (int k = 0; k < kAllanLevels; ++k)
                    if (!get_vec3(a["axis_sum_rad2_s2"][size_t(k)], s.allan.axis_sum_rad2_s2[size_t(k)]))
                        return make_error(EINVAL, "bad allan sums in noise");
            }
            if (!s.allan.plausible()) return make_error(EINVAL, "bad allan sums in noise");
        }
    }
    if (j.contains("history") && j["history"].is_array()) {
        for (const auto& e : j["history"]) {
            BootRecord b;
            if (!e.is_object() || !get_vec(e, "bias_rad_s", b.bias_rad_s) || !get_vec(e, "sigma_rad_s", b.sigma_rad_s))
                return make_error(EINVAL, "bad history entry");
            b.unix_s = number_or(e, "unix_s", 0.0);
            b.still_s = number_or(e, "still_s", 0.0);
            if (e.contains("temp_c") && e["temp_c"].is_number()) {
                b.temp_c = e["temp_c"].get<double>();
                b.has_temp = true;
            }
            // Optional (older files have none); both or neither.
            if (e.contains("transient_rad_s") || e.contains("transient_sigma_rad_s")) {
                if (!get_vec(e, "transient_rad_s", b.transient_rad_s) ||
                    !get_vec(e, "transient_sigma_rad_s", b.transient_sigma_rad_s) ||
                    b.transient_sigma_rad_s.minCoeff() < 0)
                    return make_error(EINVAL, "bad transient in a history entry");
                b.has_transient = true;
            }
            if (e.contains("early_offset_log_bf")) {  // optional (older files have none)
                const json& v = e["early_offset_log_bf"];
                if (!v.is_number() || !std::isfinite(v.get<double>()) ||
                    std::abs(v.get<double>()) > kMaxEarlyOffsetLogBf)
                    return make_error(EINVAL, "bad early_offset_log_bf in a history entry");
                b.early_offset_log_bf = v.get<double>();
                b.has_early_offset = true;
            }
            if (e.contains("settling")) {  // optional (older files have none)
                if (Status st = read_settling(e["settling"], b.settling); !st.ok()) return st.error();
            }
            s.history.push_back(b);
        }
    }
    return s;
}
}  // namespace

namespace {
bool plain_name_char(unsigned char c) { return std::isalnum(c) || c == '-' || c == '_' || c == '.'; }

// The file name before the escaping rule, which mapped every other byte to
// '_' and so gave "a/b" and "a_b" one file. Read (and renamed) once, for ids
// that it changed, when the file says it is this device's.
std::string legacy_file_name(const std::string& device_id) {
    std::string name;
    for (char c : device_id) name += plain_name_char(static_cast<unsigned char>(c)) ? c : '_';
    return name + ".state";
}
}  // namespace

std::string state_file_name(const std::string& device_id) {
    // Injective: letters, digits, '-', '_' and '.' stand for themselves, and
    // every other byte (with '%' itself) is %XX. A leading '.' is escaped too,
    // so no id names "." or ".." or a hidden file.
    std::string name;
    for (size_t i = 0; i < device_id.size(); ++i) {
        const auto c = static_cast<unsigned char>(device_id[i]);
        if (plain_name_char(c) && !(i == 0 && c == '.')) {
            name += char(c);
        } else {
            char hex[4];
            std::snprintf(hex, sizeof hex, "%%%02X", c);
            name += hex;
        }
    }
    // A file name holds 255 bytes; ".state.forgotten" and a temp suffix must fit beside it.
    constexpr size_t kMaxStem = 160;
    if (name.size() > kMaxStem) {
        char suffix[24];  // a hash of the whole id
        std::snprintf(suffix, sizeof suffix, "~%016" PRIx64, hash_name(device_id));
        name.resize(kMaxStem - std::strlen(suffix));
        while (!name.empty() && name.back() == '%') name.pop_back();  // no escape cut in half
        if (name.size() >= 2 && name[name.size() - 2] == '%') name.resize(name.size() - 2);
        name += suffix;
    }
    return name + ".state";
}

std::string StateStore::path_for(const std::string& device_id) const { return dir_ + "/" + state_file_name(device_id); }

// A state file under the old name rule is this device's if it says so; then it moves to the new name.
void StateStore::adopt_legacy_file(const std::string& device_id) const {
    const std::string old_path = dir_ + "/" + legacy_file_name(device_id), path = path_for(device_id);
    if (old_path == path || !is_regular_file(old_path) || is_regular_file(path)) return;
    auto text = read_file(old_path, kMaxStateFileBytes, "state file");
    if (!text.ok()) return;
    auto parsed = parse_state(*text);
    if (!parsed.ok() || parsed->device_id != device_id) return;  // another device's, or bad: left alone
    if (::rename(old_path.c_str(), path.c_str()) == 0)
        Logger("state", device_id).notice("state file %s renamed to %s", old_path.c_str(), path.c_str());
}

Result<UniqueFd> lock_state_dir(const std::string& dir) {
    const std::string path = dir + "/gyrod.lock";
    UniqueFd fd(::open(path.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC, 0600));
    if (!fd.valid()) return errno_error(path + ": cannot open the state dir's lock file", errno);
    struct stat st {};
    if (::fstat(fd.get(), &st) != 0 || !S_ISREG(st.st_mode))
        return make_error(EINVAL, path + ": not a regular file; refusing to use the state dir");
    if (::flock(fd.get(), LOCK_EX | LOCK_NB) != 0) {
        const int e = errno;
        char pid[32] = "";
        const ssize_t n = ::pread(fd.get(), pid, sizeof pid - 1, 0);
        pid[n > 0 ? n : 0] = 0;
        const std::string who(trim(pid));
        if (e == EWOULDBLOCK)
            return make_error(EBUSY, "state dir " + dir + " is in use by another gyrod" +
                                         (who.empty() ? std::string() : " (pid " + who + ")") + "; locked " + path);
        return errno_error(path + ": flock", e);
    }
    const std::string mine = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd.get(), 0) != 0 || ::pwrite(fd.get(), mine.data(), mine.size(), 0) != ssize_t(mine.size()))
        Logger("state").warn("%s: cannot write our pid: %s", path.c_str(), std::strerror(errno));
    return fd;
}

Status StateStore::check_dir() {
    struct stat st {};
    if (::stat(dir_.c_str(), &st) != 0) return Ok{};  // made, or reported, at the first write
    char why[256] = "";
    if (!S_ISDIR(st.st_mode))
        std::snprintf(why, sizeof why, "state dir %s is not a directory", dir_.c_str());
    else if (st.st_uid != ::geteuid() && st.st_uid != 0)
        std::snprintf(why, sizeof why, "state dir %s belongs to uid %u, not to gyrod (uid %u)", dir_.c_str(),
                      unsigned(st.st_uid), unsigned(::geteuid()));
    else if ((st.st_mode & (S_IWGRP | S_IWOTH)) != 0)
        std::snprintf(why, sizeof why, "state dir %s is writable by %s (mode %04o); chmod 0700 it", dir_.c_str(),
                      (st.st_mode & S_IWOTH) ? "others" : "its group", unsigned(st.st_mode & 07777));
    unsafe_ = why;
    if (unsafe_.empty()) return Ok{};
    return make_error(EPERM, unsafe_);
}

LoadResult StateStore::load(const std::string& device_id) const {
    LoadResult r;
    if (!unsafe_.empty()) {
        r.message = unsafe_ + ": not read";
        return r;
    }
    adopt_legacy_file(device_id);
    const std::string path = path_for(device_id);
    auto text = read_file(path, kMaxStateFileBytes, "state file");
    if (!text.ok()) {
        r.unreadable = text.error().code != ENOENT;
        r.message = r.unreadable ? text.error().message : "no stored state (new device)";
        return r;
    }
    auto parsed = parse_state(*text);
    if (parsed.ok() && parsed->device_id != device_id)
        parsed = make_error(EINVAL, "file belongs to device '" + parsed->device_id + "'");
    if (!parsed.ok()) {
        const std::string aside = path + ".corrupt";
        r.corrupt = true;
        if (::rename(path.c_str(), aside.c_str()) == 0)
            r.message = path + ": " + parsed.error().message + "; moved aside to " + aside;
        else
            r.message = path + ": " + parsed.error().message + "; could not move aside: " + std::strerror(errno);
        return r;
    }
    r.state = std::move(*parsed);
    r.message = "restored state from " + path;
    return r;
}

LoadResult StateStore::migrate(const std::string& old_id, const std::string& new_id) {
    LoadResult r;
    if (!unsafe_.empty()) return r;
    const std::string old_path = path_for(old_id);
    if (old_id == new_id || !is_regular_file(old_path)) return r;
    LoadResult old = load(old_id);
    if (!old.state) return old;  // corrupt ones are set aside by load()
    old.state->device_id = new_id;
    if (auto st = save(*old.state); !st.ok()) {
        r.message = "cannot migrate " + old_path + ": " + st.error().message;
        return r;
    }
    const std::string aside = old_path + ".migrated";
    ::rename(old_path.c_str(), aside.c_str());
    r.state = std::move(old.state);
    r.message = "migrated the state of " + old_id + " to " + path_for(new_id) + " (the old file is " + aside + ")";
    return r;
}

Result<std::string> StateStore::forget(const std::string& device_id) {
    if (!unsafe_.empty()) return make_error(EPERM, unsafe_ + ": nothing forgotten");
    const std::string path = path_for(device_id), aside = path + ".forgotten";
    if (::rename(path.c_str(), aside.c_str()) != 0) {
        if (errno == ENOENT) return std::string();
        return make_error(errno, "cannot move " + path + " aside: " + std::strerror(errno));
    }
    fsync_dir(dir_);
    return aside;
}

Status StateStore::save(const DeviceState& state) {
    if (!unsafe_.empty()) {
        ++write_errors_;
        return make_error(EPERM, unsafe_ + ": not written");
    }
    const std::string path = path_for(state.device_id);
    const std::string text = serialize_state(state);
    Status st = write_file_atomic(path, text, 0600);
    if (!st.ok() && st.error().code == ENOENT && ::mkdir(dir_.c_str(), 0700) == 0)  // the directory was removed
        st = write_file_atomic(path, text, 0600);
    if (!st.ok()) {
        ++write_errors_;
        return st;
    }
    ++writes_;
    return Ok{};
}

}  // namespace gyrod

namespace gyrod {

StateWriter::StateWriter(StateStore& store, double retry_interval_s)
    : store_(store),
      retry_interval_(std::chrono::nanoseconds(int64_t(retry_interval_s * 1e9))),
      thread_([this] { run(); }) {}

StateWriter::~StateWriter() {
    flush();
    {
        std::lock_guard<std::mutex> lock(mu_);
        stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
}

void StateWriter::submit(DeviceState state) {
    {
        std::lock_guard<std::mutex> lock(mu_);
        const std::string id = state.device_id;
        failed_.erase(id);  // superseded
        pending_[id] = std::move(state);
    }
    cv_.notify_one();
}

void StateWriter::drop(const std::string& device_id) {
    std::unique_lock<std::mutex> lock(mu_);
    pending_.erase(device_id);
    failed_.erase(device_id);
    failures_.erase(device_id);
    idle_cv_.wait(lock, [this] { return !busy_; });  // a write of it may be under way
}

void StateWriter::post(std::function<void()> job) {
    {
        std::lock_guard<std::mutex> lock(mu_);
        jobs_.push_back(std::move(job));
    }
    cv_.notify_one();
}

void StateWriter::discard(const std::string& device_id) {
    std::lock_guard<std::mutex> lock(mu_);
    pending_.erase(device_id);
    failed_.erase(device_id);
    failures_.erase(device_id);
}

void StateWriter::flush() {
    std::unique_lock<std::mutex> lock(mu_);
    for (auto& [id, st] : failed_) pending_.emplace(id, std::move(st));  // one more try each
    failed_.clear();
    // A write under way began before this call: should it fail, it gets its
    // try too (the directory may have come back meanwhile).
    if (busy_) retry_in_flight_ = true;
    cv_.notify_one();
    idle_cv_.wait(lock, [this] { return pending_.empty() && !busy_; });
}

size_t StateWriter::failing() const {
    std::lock_guard<std::mutex> lock(mu_);
    return failed_.size();
}

void StateWriter::run() {
    std::unique_lock<std::mutex> lock(mu_);
    for (;;) {
        const auto work = [this] { return stop_ || !pending_.empty() || !jobs_.empty(); };
        if (pending_.empty() && !failed_.empty()) {
            cv_.wait_until(lock, retry_at_, work);
            if (pending_.empty() && jobs_.empty() && !stop_ && std::chrono::steady_clock::now() >= retry_at_) {
                for (auto& [id, st] : failed_) pending_.emplace(id, std::move(st));
                failed_.clear();
            }
        } else {
            cv_.wait(lock, work);
        }
        if (pending_.empty() && !jobs_.empty()) {  // after the writes submitted before them
            auto job = std::move(jobs_.front());
            jobs_.pop_front();
            lock.unlock();
            try {
                job();
            } catch (const std::exception& e) {  // out of memory: that request goes unanswered, the writer goes on
                Logger("state").error("a state request failed: %s", e.what());
            }
            lock.lock();
            continue;
        }
        if (pending_.empty()) {
            if (stop_) return;
            continue;
        }
        DeviceState s = std::move(pending_.begin()->second);
        pending_.erase(pending_.begin());
        busy_ = true;
        lock.unlock();
        const Status st = store_.save(s);
        lock.lock();
        uint64_t& fails = failures_[s.device_id];
        if (!st.ok()) {
            // Log the first failure and then about once a minute, not every retry.
            if (fails++ % 12 == 0)
                Logger("state", s.device_id)
                    .error("state not saved: %s; still serving, retrying every %.0f s", st.error().message.c_str(),
                           std::chrono::duration<double>(retry_interval_).count());
            // Kept unless superseded while it was written; tried again at
            // once when a flush came meanwhile.
            if (!pending_.count(s.device_id))
                (retry_in_flight_ ? pending_ : failed_).emplace(s.device_id, std::move(s));
            retry_at_ = std::chrono::steady_clock::now() + retry_interval_;
        } else if (fails > 0) {
            Logger("state", s.device_id).notice("state saved again after %" PRIu64 " failed attempts", fails);
            fails = 0;
        }
        busy_ = false;
        retry_in_flight_ = false;
        if (pending_.empty()) idle_cv_.notify_all();
    }
}

}  // namespace gyrod
