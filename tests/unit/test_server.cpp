// The socket server in-process, with real Unix sockets: drop-oldest queues,
// partial sends that never tear a record, decimation, and the request limit.
#include <sys/socket.h>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <gyrod/client.h>
#include "daemon/event_loop.h"
#include "daemon/protocol.h"
#include "daemon/server.h"
#include "support/test_support.h"

using namespace gyrod;

namespace {
struct ServerRig {
    test::TempDir dir;
    EventLoop loop;
    ServerOptions opt;
    std::unique_ptr<Server> server;
    std::string device_json = json_quote("dev-a");
    int handled = 0;

    explicit ServerRig(double rate_hz = 100, size_t max_request_bytes = 4096) {
        REQUIRE(loop.init().ok());
        opt.socket_path = dir / "s";
        opt.max_request_bytes = max_request_bytes;
        server = std::make_unique<Server>(opt, loop, [this](const Request&, const ClientInfo&) {
            ++handled;
            return std::string("{\"class\":\"STATUS\"}\n");
        });
        server->set_device(0, "dev-a");
        server->set_device(1, "dev-b");
        server->set_max_rate(rate_hz);
        REQUIRE(server->listen().ok());
    }
    void turn(int times = 3) {
        for (int i = 0; i < times; ++i) loop.run_once(0);
    }
    client::Connection connect() {
        auto c = client::Connection::connect(opt.socket_path);
        REQUIRE(c.ok());
        turn();
        auto v = c->read_line(1000);
        REQUIRE((v.ok() && *v));
        CHECK(client::line_class(**v) == "VERSION");
        return std::move(*c);
    }
    std::string reply(client::Connection& c, const std::string& request) {
        REQUIRE(c.send(request).ok());
        for (int i = 0; i < 50; ++i) {
            turn();
            auto line = c.read_line(10);
            REQUIRE(line.ok());
            if (*line) return **line;
        }
        FAIL("no reply to " << request);
        return {};
    }
    // One sample of device 0: gyro x carries the sequence number.
    void publish(uint64_t seq, int64_t t_ns) {
        BiasEstimate e;
        e.state = CalState::Calibrated;
        server->publish(0, make_rate_record(device_json, seq, t_ns, Vec3(double(seq), 0, 0), e));
    }
};
}  // namespace

TEST_CASE("server: a full queue drops its oldest records, and partial sends never tear one", "[server]") {
    ServerRig rig;  // 100 Hz, 1 s of queue: 100 records
    auto c = rig.connect();
    CHECK(client::line_class(rig.reply(c, R"({"cmd":"watch"})")) == "WATCH");
    // Far more than the socket buffer and the queue hold; the client reads nothing meanwhile.
    const uint64_t published = 20000;
    for (uint64_t seq = 0; seq < published; ++seq) {
        rig.publish(seq, int64_t(seq) * 10'000'000);
        if (seq % 64 == 0) rig.server->flush();  // as the daemon does after each batch: partial sends happen
    }
    rig.server->flush();
    REQUIRE(rig.server->total_drops() > 0);
    std::vector<uint64_t> seqs;
    uint64_t last_drops = 0;
    for (int idle = 0; idle < 20;) {
        rig.turn();
        auto line = c.read_line(20);
        REQUIRE(line.ok());
        if (!*line) {
            ++idle;
            continue;
        }
        idle = 0;
        auto r = client::parse_rate(**line);
        INFO(**line);
        REQUIRE(r);  // a whole record, never a torn one
        CHECK(r->gyro[0] == double(r->seq));
        seqs.push_back(r->seq);
        last_drops = r->drops;
    }
    REQUIRE(!seqs.empty());
    for (size_t i = 1; i < seqs.size(); ++i) CHECK(seqs[i] > seqs[i - 1]);
    // The newest records survive: the queue's tail is the last ones published, without a hole.
    CHECK(seqs.back() == published - 1);
    size_t tail = 1;
    while (tail < seqs.size() && seqs[seqs.size() - 1 - tail] == published - 1 - tail) ++tail;
    CHECK(tail >= 90);  // the queue (100 records) less a hole after a record sent in part
    CHECK(last_drops == rig.server->total_drops());
    CHECK(seqs.size() + last_drops == published);
}

TEST_CASE("server: a decimated watch averages each period", "[server]") {
    ServerRig rig;
    auto c = rig.connect();
    const auto ack = nlohmann::json::parse(rig.reply(c, R"({"cmd":"watch","rate":10})"));
    CHECK(ack["rate"].get<double>() == 10);
    for (uint64_t seq = 0; seq < 100; ++seq) rig.publish(seq, int64_t(seq) * 10'000'000);  // 1 s at 100 Hz
    rig.server->flush();
    rig.turn();
    std::vector<client::Rate> lines;
    for (int i = 0; i < 20; ++i) {
        auto line = c.read_line(20);
        REQUIRE(line.ok());
        if (!*line) break;
        if (auto r = client::parse_rate(**line)) lines.push_back(*r);
    }
    REQUIRE(lines.size() == 10);
    for (size_t k = 0; k < lines.size(); ++k) {
        // Ten samples per 100 ms: the mean of seq 10k .. 10k+9.
        CHECK(lines[k].gyro[0] == Approx(10.0 * double(k) + 4.5));
        CHECK(lines[k].seq == 10 * k + 9);
    }
}

TEST_CASE("server: an over-long request gets an ERROR and the connection stays usable", "[server]") {
    ServerRig rig(100, 64);
    auto c = rig.connect();
    const auto err = rig.reply(c, std::string(100, 'x'));
    CHECK(client::line_class(err) == "ERROR");
    CHECK(err.find("request longer than 64 bytes refused") != std::string::npos);
    CHECK(client::line_class(rig.reply(c, R"({"cmd":"status"})")) == "STATUS");
    CHECK(rig.handled == 1);
    CHECK(client::line_class(rig.reply(c, R"({"cmd":"watch","device":"nope"})")) == "ERROR");
}

TEST_CASE("server: clients are counted and each gets only its device", "[server]") {
    ServerRig rig;
    auto a = rig.connect();
    auto b = rig.connect();
    CHECK(rig.server->client_count() == 2);
    rig.reply(a, R"({"cmd":"watch","device":"dev-b"})");
    rig.reply(b, R"({"cmd":"watch","device":"dev-a"})");
    bool plain = false, raw = false;
    rig.server->wanted_formats(0, plain, raw);
    CHECK(plain);
    CHECK_FALSE(raw);
    rig.publish(1, 1'000'000);
    rig.server->flush();
    rig.turn();
    auto got_b = b.read_line(100);
    REQUIRE((got_b.ok() && *got_b));
    CHECK(client::parse_rate(**got_b));
    auto got_a = a.read_line(50);
    REQUIRE(got_a.ok());
    CHECK_FALSE(*got_a);  // dev-a's sample is not for a
}
