// The Unix socket server. Non-blocking throughout: every client has a bounded
// queue of fixed-size records allocated at connect; when it is full the oldest
// record is dropped and counted, and a client that stays full past a timeout
// is disconnected. publish() never waits on any client.
#pragma once
#include <sys/types.h>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "daemon/event_loop.h"
#include "daemon/options.h"
#include "daemon/protocol.h"

namespace gyrod {

struct ClientInfo {
    int id = 0;
    pid_t pid = 0;
    uid_t uid = 0;
    gid_t gid = 0;
};

class Server {
public:
    // Answers a request (not watch/unwatch, which the server handles itself),
    // returning the reply line(s).
    using RequestHandler = std::function<std::string(const Request&, const ClientInfo&)>;

    Server(const ServerOptions& options, EventLoop& loop, std::vector<std::string> device_ids, double max_rate_hz,
           RequestHandler handler);
    ~Server();

    // Binds and listens on options.socket_path (replacing a stale socket file).
    Status listen();
    // Serves on an already-listening socket (socket activation).
    Status adopt(int listen_fd);

    // Queues one sample for every client watching device `device`. `prefix` is
    // the RATE line without its closing brace, and raw_prefix the same with raw.
    void publish(int device, const RateRecord& rec, std::string_view prefix, std::string_view raw_prefix);
    // Sends an event line (a DEVICE message) to every client watching `device`,
    // then flushes. Not for the sample path: it may allocate.
    void notify_watchers(int device, const std::string& line);
    // Writes what can be written now. Call after a batch of publish().
    void flush();
    // Stall timeouts and deferred removal; call about once a second.
    void housekeeping(int64_t now_ns);

    size_t client_count() const;
    // Which JSON variants some client of `device` needs, so the caller formats only those.
    void wanted_formats(int device, bool& plain, bool& raw) const;
    uint64_t total_drops() const { return total_drops_; }
    uint64_t clients_served() const { return clients_served_; }

private:
    struct Client;
    void on_accept();
    void on_client(Client& c, uint32_t events);
    void handle_line(Client& c, std::string_view line);
    void start_watch(Client& c, const Request& req);
    void queue_ctrl(Client& c, std::string text);
    void flush_client(Client& c);
    void update_interest(Client& c);
    void kill(Client& c, const char* why);
    void reap();
    char* push_slot(Client& c);

    ServerOptions opt_;
    EventLoop& loop_;
    std::vector<std::string> device_ids_;
    RequestHandler handler_;
    UniqueFd listen_fd_;
    bool own_socket_file_ = false;
    size_t slots_;
    std::vector<std::unique_ptr<Client>> clients_;
    int next_id_ = 1;
    uint64_t total_drops_ = 0, clients_served_ = 0;
    int64_t now_ns_ = 0;
};

}  // namespace gyrod
