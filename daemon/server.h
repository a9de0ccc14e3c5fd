// The Unix socket server. Non-blocking throughout, and bounded for hostile
// clients (docs/protocol.md, "Client limits"):
//  - each watching client has a queue of records (record_queue.h) that grows
//    with what it has queued, to about client_queue_s of data; when it is full
//    the oldest record is dropped and counted, and a client full past the
//    stall timeout is disconnected. publish() never waits on any client.
//  - at most accepts_per_wake connections are taken per wake-up, so a client
//    connecting in a loop cannot starve the rest; a closed client is freed at
//    once; an idle client (no watch, no request for idle_drop_s) gives its
//    place to a new one when all places are taken.
//  - a client that closes its sending side still gets its pending replies.
//  - requests are read one line at a time, at most requests_per_wake per
//    wake-up; a client whose replies are not read (max_reply_bytes queued) or
//    whose answer is deferred is not read until then: the rest stays in its
//    socket. Its replies are never dropped; unread past the stall timeout, it
//    is disconnected.
//  - accept() out of file descriptors (EMFILE) turns that client away with a
//    spare descriptor kept for it, instead of spinning on the listener.
#pragma once
#include <sys/stat.h>
#include <sys/types.h>

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "daemon/clock_offsets.h"
#include "daemon/event_loop.h"
#include "daemon/options.h"
#include "daemon/protocol.h"
#include "daemon/record_queue.h"

namespace gyrod {

struct ClientInfo {
    int id = 0;
    pid_t pid = 0;
    uid_t uid = 0;
    gid_t gid = 0;
};

class Server {
public:
    // Answers a request (not watch/unwatch/version, which the server handles
    // itself), returning the reply line(s); or nullopt when the answer needs
    // work off the event loop (disk), which then comes by reply(). Until it
    // does, that client's further requests wait unread, so answers keep order.
    using RequestHandler = std::function<std::optional<std::string>(const Request&, const ClientInfo&)>;

    // `clock` reads the clocks whose offsets WATCH and CLOCK lines carry (tests step it).
    Server(const ServerOptions& options, EventLoop& loop, RequestHandler handler, ClockReader clock = clock_ns);
    ~Server();

    // Binds and listens on options.socket_path. A file already there is
    // replaced only when it is a socket that no live gyrod answers on.
    Status listen();
    // Serves on an already-listening socket (socket activation).
    Status adopt(int listen_fd);

    // The devices clients can watch by id, by device index ("" = none there).
    void set_device(int index, const std::string& id);
    // The fastest device's rate: queues hold client_queue_s of it.
    void set_max_rate(double rate_hz);

    // Queues one sample for every client watching device `device`, in each
    // client's form: the JSON variants some client reads are formatted once
    // each, binary and decimated records per client. Allocates nothing.
    void publish(int device, const RateRecord& rec);
    // One sample as the source delivered it, to the clients watching samples
    // (gyroctl record). Allocates nothing; returns at once when none does.
    void publish_sample(int device, const Sample& s);
    // Sends an event line (a DEVICE message) to every client watching `device`,
    // then flushes. Not for the sample path: it may allocate.
    void notify_watchers(int device, const std::string& line);
    // Writes what can be written now. Call after a batch of publish().
    void flush();
    // The answer to a request the handler deferred; nothing when that client has gone.
    void reply(int client_id, const std::string& text);
    // Stall timeouts, and a CLOCK line to every watcher when the clock
    // offsets moved; call a few times a second.
    void housekeeping(int64_t now_ns);
    const ClockOffsets& clock_offsets() const { return clock_.told(); }

    size_t client_count() const;
    // Which JSON variants some client of `device` needs, so the caller formats only those.
    void wanted_formats(int device, bool& plain, bool& raw) const;
    uint64_t total_drops() const { return total_drops_; }
    uint64_t clients_served() const { return clients_served_; }
    size_t queue_chunks() const { return pool_.chunks(); }

private:
    struct Client;
    void on_accept();
    bool make_room(int64_t now_ns);  // drops the longest-idle idle client; false if none
    void add_client(UniqueFd fd);
    void on_client(Client& c, uint32_t events);
    bool read_requests(Client& c);               // false when the peer closed its side or failed
    bool takes_requests(const Client& c) const;  // false while its replies pile up or one is deferred
    void handle_line(Client& c, std::string_view line);
    void start_watch(Client& c, const Request& req);
    void queue_ctrl(Client& c, std::string text);
    void push_record(Client& c, const RateRecord& rec, int device, std::string_view prefix);
    void push_decimated(Client& c, const RateRecord& rec, int device);
    void flush_client(Client& c);
    void finish_if_done(Client& c);
    void update_interest(Client& c);
    void kill(Client& c, const char* why);
    void reap();
    size_t queue_records() const;
    void count_sample_watchers();
    bool tell_clock_step();  // true when it queued a CLOCK line

    ServerOptions opt_;
    EventLoop& loop_;
    std::vector<std::string> device_ids_;   // by device index
    std::vector<std::string> device_json_;  // the same, JSON-quoted (SAMPLE lines)
    RequestHandler handler_;
    void on_accept_error(int error, int64_t now_ns);
    void log_connections(int64_t now_ns);

    UniqueFd listen_fd_;
    UniqueFd spare_fd_;                        // held for EMFILE: closed to accept and turn away one client
    int64_t listen_paused_ns_ = 0;             // the listener is out of the loop since (no fd to accept with)
    uint64_t connects_ = 0, disconnects_ = 0;  // since the last count logged
    int64_t connections_logged_ns_ = 0;
    bool own_socket_file_ = false;
    dev_t socket_dev_ = 0;
    ino_t socket_ino_ = 0;
    double max_rate_hz_ = 1;
    ChunkPool pool_;  // before clients_: their queues borrow from it
    std::vector<std::unique_ptr<Client>> clients_;
    bool any_dead_ = false;
    int next_id_ = 1;
    uint64_t total_drops_ = 0, clients_served_ = 0;
    size_t sample_watchers_ = 0;  // clients watching samples (counted at watch, unwatch and reap)
    int64_t now_ns_ = 0;
    ClockWatch clock_;
};

}  // namespace gyrod
