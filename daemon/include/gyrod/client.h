// libgyrod-client: a C++ client of gyrod, the IMU gyro bias daemon, over its
// Unix socket (protocol v1, gyrod-protocol(7)). This header and the others in
// <gyrod/> stand alone: they include only the standard library.
//
//   auto c = gyrod::client::Client::connect();          // /run/gyrod/gyrod.sock
//   if (!c) { std::cerr << c.error().message; return; }
//   c->wait_calibrated("", 30);                          // every device, 30 s at most
//   c->watch({.rate_hz = 10});
//   while (auto item = c->next(1000))
//       if (*item)
//           if (auto* r = std::get_if<gyrod::client::Rate>(&**item)) use(r->gyro);
//
// A Client is one connection; it is not thread-safe (use one per thread).
// Errors are values (Result), typed by Errc; nothing throws.
#pragma once
#include <cassert>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#if defined(GYROD_CLIENT_BUILD)
#define GYROD_CLIENT_API __attribute__((visibility("default")))
#else
#define GYROD_CLIENT_API
#endif

namespace gyrod::client {

inline constexpr const char* kDefaultSocket = "/run/gyrod/gyrod.sock";
inline constexpr int kProtocolVersion = 1;  // what this library speaks
// How long connect() waits for gyrod's VERSION line. A socket-activated
// gyrod is started by the first connection and must exec, read its
// configuration and open its devices first: seconds on a slow board.
inline constexpr int kConnectTimeoutMs = 15000;

// --- Errors -----------------------------------------------------------------

enum class Errc {
    connect_failed = 1,  // no gyrod at the socket (system_errno says why: ENOENT, ECONNREFUSED, EACCES)
    closed,              // gyrod closed the connection
    timeout,             // no answer (or no state reached) in time
    protocol,            // a line that is not protocol v1
    version_mismatch,    // gyrod speaks another protocol version
    refused,             // gyrod answered with an ERROR line; message is its text
    io,                  // a send or receive failed (system_errno)
    invalid_argument,    // the caller's input cannot be sent (e.g. a state that is not a JSON object)
};
GYROD_CLIENT_API const char* to_string(Errc code);

struct Error {
    Errc code = Errc::io;
    int system_errno = 0;
    std::string message;  // for people: what failed and why
};

template <class T>
class Result {
public:
    Result(T value) : v_(std::move(value)) {}      // NOLINT: implicit on purpose
    Result(Error error) : v_(std::move(error)) {}  // NOLINT
    bool ok() const { return v_.index() == 0; }
    explicit operator bool() const { return ok(); }
    T& value() {
        assert(ok());
        return std::get<0>(v_);
    }
    const T& value() const {
        assert(ok());
        return std::get<0>(v_);
    }
    T& operator*() { return value(); }
    const T& operator*() const { return value(); }
    T* operator->() { return &value(); }
    const T* operator->() const { return &value(); }
    const Error& error() const {
        assert(!ok());
        return std::get<1>(v_);
    }

private:
    std::variant<T, Error> v_;
};

struct Ok {};
using Status = Result<Ok>;

// --- What gyrod sends ---------------------------------------------------------

struct Version {
    std::string release;  // gyrod's version, e.g. "0.2.0"
    int proto = 0;        // protocol version
};

// One served sample: RATE (JSON) or a binary record.
struct Rate {
    std::string device;                // id (JSON), or the device index as text (binary)
    uint64_t seq = 0;                  // per device; a jump means samples were lost
    int64_t t_ns = 0;                  // CLOCK_MONOTONIC, ns
    double gyro[3] = {0, 0, 0};        // corrected angular rate, body frame (rad/s)
    double bias[3] = {0, 0, 0};        // the bias removed (rad/s)
    double bias_sigma[3] = {0, 0, 0};  // its 1-sigma (rad/s)
    bool has_raw = false;
    double raw[3] = {0, 0, 0};  // uncorrected rate, with raw=true or binary version 2 (rad/s)
    std::string state;          // prior, waiting-still, calibrating, calibrated, moving, tracking
    uint64_t drops = 0;         // records this client lost by reading too slowly
    // The whole IMU (JSON lines, binary version 2). Absent fields are false/empty, never zero.
    bool has_gyro_sigma = false;
    double gyro_sigma[3] = {0, 0, 0};  // 1-sigma of gyro as a measurement (rad/s): sqrt of the covariance diagonal
    bool has_accel = false;
    double accel[3] = {0, 0, 0};  // specific force, the same body frame (m/s^2)
    bool has_temp = false;
    double temp_c = 0;  // sensor temperature (degC)
    std::string frame;  // the body frame's name (frame= of the source, else the device id); "" in binary
    // t_ns on CLOCK_REALTIME and CLOCK_BOOTTIME, from the offsets gyrod last
    // told (WATCH, CLOCK): set by Client::next(), 0 from parse_rate() alone.
    int64_t realtime_ns = 0, boottime_ns = 0;
};

// The offsets that put t_ns on the other clocks: realtime = t_ns + realtime_offset_ns.
struct ClockOffsets {
    int64_t realtime_offset_ns = 0, boottime_offset_ns = 0;
    int64_t measured_t_ns = 0;   // CLOCK_MONOTONIC when gyrod measured them
    int64_t uncertainty_ns = 0;  // half gyrod's read window
    bool known = false;          // a WATCH or CLOCK line has told them
};

// A DEVICE event: a device's data stopped, flows again, or it was removed.
struct DeviceEvent {
    std::string device, state, message;
};

using WatchItem = std::variant<Rate, DeviceEvent>;

struct DeviceInfo {
    std::string id, source;  // the device id, and its source URI
    double rate_hz = 0;
    int index = 0;      // the binary record's device index
    std::string frame;  // the body frame's name (frame= of the source, else the id)
};

struct DeviceStatus {
    std::string id, source, state, method;  // state "no-data" while a device has none, "ended" after a replay
    double rate_hz = 0, rate_measured_hz = 0;
    // rad/s; before any data there is no estimate: bias NaN, bias_sigma +infinity.
    double bias[3] = {0, 0, 0}, bias_sigma[3] = {0, 0, 0};
    bool still = false;
    double still_s = 0, calib_window_s = 0;
    uint64_t samples = 0, gaps = 0, nonfinite = 0, rejected = 0;
    bool connected = false;  // the source's link
    std::string last_error;  // why a device has no data, when it says
};

struct DaemonStatus {
    double uptime_s = 0;
    uint64_t clients = 0, drops = 0, state_writes = 0, state_write_errors = 0, state_unsaved_devices = 0;
    std::vector<DeviceStatus> devices;
    std::string json;  // the STATUS line as gyrod sent it, for fields this library does not name
};

// A device's stored calibration (gyroctl state): the state file's object.
struct StoredCalibration {
    std::string device, file;  // the device id, and its state file in gyrod's state directory
    std::string state_json;    // the state as a JSON object (export form), "" when none is stored
    std::string message;       // why none is, when it says
};

struct WatchOptions {
    std::string device;      // "" = every device
    double rate_hz = 0;      // 0 = every sample; else averaged to this rate (Hz)
    bool raw = false;        // also the uncorrected rate (JSON only)
    bool binary = false;     // fixed binary records instead of JSON lines
    int binary_version = 1;  // 1: 96 bytes (any gyrod); 2: 160 bytes with accel, temperature, gyro_sigma and raw
};

// The version this library was built as (<gyrod/version.h>), e.g. "0.2.0".
GYROD_CLIENT_API const char* library_version();

// True for the states a calibrated device is in: calibrated, moving, tracking.
GYROD_CLIENT_API bool is_calibrated_state(std::string_view state);

// --- The protocol's lines ---------------------------------------------------

// A RATE line; nullopt for any other class or a malformed line.
GYROD_CLIENT_API std::optional<Rate> parse_rate(std::string_view line);
// One binary record of either version (<gyrod/binary_record.h>); nullopt if the magic or size is wrong.
GYROD_CLIENT_API std::optional<Rate> parse_binary_rate(const char* record, size_t size);
// The offsets of a WATCH reply or a CLOCK line; nullopt for any other line.
GYROD_CLIENT_API std::optional<ClockOffsets> parse_clock(std::string_view line);
// The "class" of a line, or "" if it is not a JSON object with one.
GYROD_CLIENT_API std::string line_class(std::string_view line);

// A connection that sends request lines and reads reply lines and records.
class GYROD_CLIENT_API Connection {
public:
    static Result<Connection> connect(const std::string& socket_path = kDefaultSocket);
    Connection(Connection&& other) noexcept;
    Connection& operator=(Connection&& other) noexcept;
    Connection(const Connection&) = delete;
    Connection& operator=(const Connection&) = delete;
    ~Connection();

    Status send(std::string_view request_line);  // appends '\n' if missing
    // One line without its '\n'; nullopt on timeout; Errc::closed at EOF.
    Result<std::optional<std::string>> read_line(int timeout_ms);
    // Exactly n bytes; nullopt on timeout.
    Result<std::optional<std::string>> read_bytes(size_t n, int timeout_ms);
    // One binary record of either version, by the size in its header; nullopt on timeout.
    Result<std::optional<std::string>> read_record(int timeout_ms);
    // The next byte without taking it ('{' starts a line, 'G' a binary record); nullopt on timeout.
    Result<std::optional<char>> peek(int timeout_ms);
    int fd() const { return fd_; }

private:
    explicit Connection(int fd) : fd_(fd) {}
    Result<bool> fill(int timeout_ms);
    int fd_ = -1;
    std::string buf_;
    size_t scan_ = 0;
};

// --- The client -------------------------------------------------------------

class GYROD_CLIENT_API Client {
public:
    // Connects and reads gyrod's VERSION line: Errc::version_mismatch when it
    // speaks another protocol version, Errc::timeout when none comes.
    static Result<Client> connect(const std::string& socket_path = kDefaultSocket, int timeout_ms = kConnectTimeoutMs);
    const Version& version() const { return version_; }

    Result<DaemonStatus> status(const std::string& device = "", int timeout_ms = 5000);
    Result<std::vector<DeviceInfo>> devices(int timeout_ms = 5000);
    // The devices whose calibration restarts.
    Result<std::vector<std::string>> recalibrate(const std::string& device = "", int timeout_ms = 5000);
    // gyrod reads its configuration again; the RELOAD line says what changed.
    Result<std::string> reload(int timeout_ms = 10000);

    // The calibration gyrod keeps per device (on disk, newest first written).
    Result<std::vector<StoredCalibration>> stored_calibrations(const std::string& device = "", int timeout_ms = 10000);
    // Forgets the stored calibration (the file is kept aside as *.forgotten) and
    // this boot's: the device calibrates from scratch. Returns the devices.
    Result<std::vector<std::string>> forget(const std::string& device = "", int timeout_ms = 10000);
    // Imports a state object (an export, or {"bias_rad_s":[..],"sigma_rad_s":[..]}):
    // written, then served at once as the device's prior. `device` overrides the
    // state's own "device".
    Result<StoredCalibration> import_calibration(const std::string& state_json, const std::string& device = "",
                                                 int timeout_ms = 10000);

    // From now on, next() returns records: Rate lines (or binary records) and DEVICE events.
    Status watch(const WatchOptions& options = {}, int timeout_ms = 5000);
    Status unwatch(int timeout_ms = 5000);
    // The next record; nullopt when none came within timeout_ms. A Rate
    // comes with realtime_ns and boottime_ns from the latest clock offsets.
    Result<std::optional<WatchItem>> next(int timeout_ms);
    // The clock offsets gyrod last told (the WATCH reply, then CLOCK lines).
    const ClockOffsets& clock() const { return clock_; }

    // Until `device` ("" = every device) is calibrated (calibrated, moving or
    // tracking), or in `state` for wait_for_state(); Errc::timeout after timeout_s,
    // Errc::refused at once for an unknown device or one whose replay ended.
    Status wait_calibrated(const std::string& device, double timeout_s);
    Status wait_for_state(const std::string& device, const std::string& state, double timeout_s);

    // The connection underneath, for requests this library does not name.
    Connection& connection() { return conn_; }
    // One request line, and the reply line of `reply_class` (Errc::refused for an ERROR).
    Result<std::string> request(const std::string& line, const std::string& reply_class, int timeout_ms);

private:
    explicit Client(Connection conn) : conn_(std::move(conn)) {}
    WatchItem stamped(WatchItem item) const;  // realtime_ns, boottime_ns from clock_
    Connection conn_;
    Version version_;
    bool binary_ = false;
    ClockOffsets clock_;
    std::vector<std::string> pending_;  // DEVICE events read while waiting for a reply
};

}  // namespace gyrod::client
