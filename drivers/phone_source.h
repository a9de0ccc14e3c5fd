// Phone sensor streams over a serial tty, UDP or TCP.
//
//   serial:/dev/ttyACM0,115200[,parity=n|e|o][,stop=1|2][,flow=none|rtscts|xonxoff][,format=...]
//   udp:[ADDR]:PORT[,format=...]            (binds; one line or more per datagram)
//   tcp:HOST:PORT[,format=...]              (connects, reconnects with backoff)
//   tcp-listen:[ADDR]:PORT[,format=...]     (accepts one phone; a newer connection replaces the old)
//
// Common options: format=hyperimu|sensorstream|phyphox|csv|auto (default auto),
// rate=HZ (nominal, for the estimator until measured; default 100),
// units=rad/s|deg/s and time=s|ms|ns (csv), sensors=N,gyro=I,accel=J,ts=0|1 (hyperimu),
// device=NAME (the state-file id; default from the URI), and for udp: and
// tcp-listen: allow=ADDR[/PREFIX][;ADDR[/PREFIX]...], the peers that may feed
// it (others are refused, counted and logged once per 10 s; default any).
//
// Non-blocking in the event loop: fd() is an inner epoll set holding the
// connection, the listening socket and a retry timer. Phone timestamps are
// mapped onto CLOCK_MONOTONIC by ClockSync. Single-threaded: everything runs
// on the event loop, so nothing here is locked.
#pragma once
#include <netinet/in.h>

#include "drivers/phone_formats.h"
#include "drivers/reconnect.h"
#include "drivers/source.h"
#include "drivers/source_uri.h"
#include "drivers/time_guard.h"
#include "model/base/unique_fd.h"
#include "model/clock_sync.h"

namespace gyrod {

struct PhoneOptions {
    enum class Transport { Serial, Udp, Tcp, TcpListen } transport = Transport::Udp;
    std::string path;  // serial device
    std::string host;  // tcp peer or bind address ("" = any)
    int port = 0;
    int baud = 115200;
    char parity = 'n';  // n, e, o
    int stop_bits = 1;
    std::string flow = "none";  // none, rtscts, xonxoff
    PhoneFormat format = PhoneFormat::Auto;
    PhoneLineOptions line;
    double nominal_rate_hz = 100;   // until the stream's rate is measured (Hz)
    size_t max_line_bytes = 1024;   // longer lines are dropped (bytes)
    double retry_initial_s = 0.1;   // first reconnect attempt after a loss (s)
    double retry_max_s = 5.0;       // reconnect backoff cap (s)
    double presence_check_s = 0.5;  // a lost serial path is looked for this often, whatever the backoff (s)
    std::string device_name;        // state-file id part; "" = derived from the URI
    // udp:, tcp-listen: the peers that may feed the source (allow=ADDR[/PREFIX];...); empty = any.
    struct Net {
        uint32_t addr = 0, mask = 0;  // host byte order
    };
    std::vector<Net> allow;
};

// allow=10.0.0.0/8;192.168.1.7: IPv4 addresses, each with an optional prefix length.
Result<std::vector<PhoneOptions::Net>> parse_allow_list(std::string_view text);
bool peer_allowed(const std::vector<PhoneOptions::Net>& allow, uint32_t addr_host_order);

Result<PhoneOptions> phone_options_from_uri(SourceUri& uri);

// The id of the phone at tty_path from the udev links that resolve to it:
// "phone-serial-usb-Google_Pixel_7_1A2B3C-if00" for a by-id link (vendor,
// product and serial number), "phone-serial-path-..." for a by-path link (the
// USB port); "" when none does. link_dirs: by-id first, then by-path.
std::string serial_device_id(const std::string& tty_path, const std::vector<std::string>& link_dirs);

class PhoneSource final : public Source {
public:
    PhoneSource(PhoneOptions options, std::string uri);
    Status open() override;
    int fd() const override { return epoll_.get(); }
    Result<size_t> read(std::span<Sample> out) override;
    std::string device_id() const override { return device_id_; }
    std::vector<std::string> legacy_ids() const override { return legacy_ids_; }
    double rate_hz() const override { return opt_.nominal_rate_hz; }
    const std::string& uri() const override { return uri_; }
    SourceHealth health() const override;
    std::string presence_path() const override;

private:
    Status bind_local();     // udp / tcp-listen
    void identify_serial();  // the tty by its udev links
    Status connect_now();    // serial open / tcp connect; schedules a retry on failure
    void drop_connection(const std::string& why);
    void adopt_connection();  // conn_ is a new link: watch it, reset framing and clock
    bool accept_phone_time(double phone_time_s, int64_t arrival_ns);  // the time policy; false: drop the line
    void schedule_retry();
    void arm_timer(double delay_s);
    void on_retry_timer();
    void on_bytes(const char* data, size_t n, bool datagram);
    void on_line(std::string_view line);
    void watch(int fd, bool add);

    PhoneOptions opt_;
    std::string uri_, device_id_;
    Logger log_;
    LinkHealth health_;
    std::vector<std::string> legacy_ids_;
    bool identified_ = false;
    Backoff backoff_;
    int64_t retry_due_ns_ = 0;                          // the backoff's next attempt (CLOCK_MONOTONIC)
    bool serial_path_absent_ = false;                   // at the last presence check: its return is tried at once
    UniqueFd epoll_, conn_, listen_, timer_, pending_;  // pending_: an eventfd, set while lines wait
    // Framing: a fixed buffer of received bytes, lines cut at '\n'.
    std::vector<char> buf_;
    size_t buf_len_ = 0;
    bool discarding_ = false;  // inside an over-long line: drop to the next newline
    std::vector<char> dgram_;
    // Parsed samples waiting for room in the caller's span.
    std::vector<Sample> ready_;
    size_t ready_head_ = 0, ready_len_ = 0;
    PhoneFormat format_;
    ClockSync clock_;
    TimeGuard time_guard_;  // phone time back or jumping: dropped, counted, a new base adopted
    double last_phone_s_ = -1e300;
    double period_s_ = 0;  // measured (median-ish EMA of steps)
    uint64_t next_seq_ = 0;
    int64_t last_t_ns_ = 0;
    uint64_t verdicts_[kLineVerdicts] = {};
    uint64_t duplicates_ = 0, out_of_order_ = 0, gaps_ = 0, lines_ = 0;
    uint64_t refused_peers_ = 0, kernel_drops_ = 0;  // not in allow=; datagrams the kernel dropped (SO_RXQ_OVFL)
    LimitedLog refused_log_{log_, LogLevel::Warning};
    bool allowed_peer(const sockaddr_in& peer);
    ssize_t receive_datagram();
};

}  // namespace gyrod
