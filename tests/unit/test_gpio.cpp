// GPIO behaviour on a fake chip: line parsing, debouncing with kernel
// timestamps, the LED pattern, the stationary hint, and missing hardware.
#include <sys/eventfd.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <deque>
#include <map>

#include "daemon/gpio.h"

using namespace gyrod;

namespace {
struct FakeLine {
    std::deque<GpioEdge> edges;
    bool level = false;
    std::vector<bool> outputs;
    int fd = ::eventfd(0, EFD_NONBLOCK);
    ~FakeLine() { ::close(fd); }
    void edge(bool active, int64_t t_ns) {
        edges.push_back({active, t_ns});
        level = active;
        const uint64_t one = 1;
        (void)!::write(fd, &one, sizeof one);
    }
};

class FakeAccess final : public GpioAccess {
public:
    std::map<std::string, FakeLine> lines;  // by configured text
    Result<std::unique_ptr<GpioOutput>> open_output(const GpioLine& l) override {
        auto it = lines.find(l.text);
        if (it == lines.end()) return make_error(ENOENT, "gpio " + l.text + ": no such chip");
        struct Out final : GpioOutput {
            FakeLine& line;
            explicit Out(FakeLine& f) : line(f) {}
            Status set(bool on) override {
                line.outputs.push_back(on);
                return Ok{};
            }
        };
        return std::unique_ptr<GpioOutput>(std::make_unique<Out>(it->second));
    }
    Result<std::unique_ptr<GpioInput>> open_input(const GpioLine& l) override {
        auto it = lines.find(l.text);
        if (it == lines.end()) return make_error(ENOENT, "gpio " + l.text + ": no such chip");
        struct In final : GpioInput {
            FakeLine& line;
            explicit In(FakeLine& f) : line(f) {}
            int fd() const override { return line.fd; }
            Result<size_t> read_edges(std::span<GpioEdge> out) override {
                uint64_t v;
                (void)!::read(line.fd, &v, sizeof v);
                size_t n = 0;
                while (n < out.size() && !line.edges.empty()) {
                    out[n++] = line.edges.front();
                    line.edges.pop_front();
                }
                return n;
            }
            Result<bool> level() override { return line.level; }
        };
        return std::unique_ptr<GpioInput>(std::make_unique<In>(it->second));
    }
};
}  // namespace

TEST_CASE("gpio lines parse as CHIP:OFFSET or a name, '!' for active-low", "[gpio]") {
    auto a = parse_gpio_line("gpiochip0:17");
    REQUIRE(a.ok());
    CHECK(a->chip == "gpiochip0");
    CHECK(a->offset == 17);
    CHECK_FALSE(a->active_low);
    auto b = parse_gpio_line("!LED_STATUS");
    REQUIRE(b.ok());
    CHECK(b->name == "LED_STATUS");
    CHECK(b->active_low);
    auto c = parse_gpio_line("/dev/gpiochip1:3");
    REQUIRE(c.ok());
    CHECK(c->chip == "/dev/gpiochip1");
    for (const char* bad : {"", "!", "gpiochip0:", ":4", "gpiochip0:x", "gpiochip0:99999"}) {
        INFO(bad);
        CHECK_FALSE(parse_gpio_line(bad).ok());
    }
}

TEST_CASE("the button is debounced on kernel timestamps: bounce gives one press", "[gpio]") {
    Debouncer d(50'000'000);
    const int64_t ms = 1'000'000;
    int presses = 0;
    // Press with contact bounce, release with bounce, press again later.
    for (auto [active, t] : std::vector<std::pair<bool, int64_t>>{{true, 1000 * ms},
                                                                  {false, 1002 * ms},
                                                                  {true, 1003 * ms},
                                                                  {false, 1005 * ms},
                                                                  {true, 1007 * ms},
                                                                  {false, 1300 * ms},
                                                                  {true, 1301 * ms},
                                                                  {false, 1302 * ms},
                                                                  {true, 2000 * ms}})
        presses += d.press({active, t}) ? 1 : 0;
    CHECK(presses == 2);
}

TEST_CASE("the status LED: on while calibrating, off when calibrated, 2 Hz blink on a fault", "[gpio]") {
    CHECK(status_led_on(CalState::WaitingStill, false, 0));
    CHECK(status_led_on(CalState::Calibrating, false, 0));
    CHECK(status_led_on(CalState::Prior, false, 0));
    CHECK_FALSE(status_led_on(CalState::Calibrated, false, 0));
    CHECK_FALSE(status_led_on(CalState::Tracking, false, 0));
    CHECK(status_led_on(CalState::Calibrated, true, 0));
    CHECK_FALSE(status_led_on(CalState::Calibrated, true, 250'000'000));
    CHECK(status_led_on(CalState::Calibrated, true, 500'000'000));
}

TEST_CASE("the controller drives the LED, reports presses and the stationary hint", "[gpio]") {
    FakeAccess fake;
    fake.lines["gpiochip0:1"];
    fake.lines["gpiochip0:2"];
    fake.lines["!PARK_BRAKE"];
    GpioOptions o;
    o.led = "gpiochip0:1";
    o.button = "gpiochip0:2";
    o.stationary = "!PARK_BRAKE";
    GpioController g(o, fake);
    std::vector<std::string> warnings;
    REQUIRE(g.open(warnings).ok());
    CHECK(warnings.empty());
    CHECK(g.button_fd() >= 0);
    g.update_led(CalState::Calibrating, false, 0);
    g.update_led(CalState::Calibrating, false, 1);  // unchanged: not written again
    g.update_led(CalState::Calibrated, false, 2);
    CHECK(fake.lines["gpiochip0:1"].outputs == std::vector<bool>{true, false});
    fake.lines["gpiochip0:2"].edge(true, 1'000'000'000);
    fake.lines["gpiochip0:2"].edge(false, 1'001'000'000);
    CHECK(g.on_button());
    CHECK_FALSE(g.on_button());
    CHECK(g.stationary_hint_now() == -1);
    fake.lines["!PARK_BRAKE"].edge(true, 5);
    CHECK(g.stationary_hint_now() == +1);
}

TEST_CASE("missing GPIO hardware is a warning, or an error when required", "[gpio]") {
    FakeAccess fake;
    GpioOptions o;
    o.led = "gpiochip9:0";
    {
        GpioController g(o, fake);
        std::vector<std::string> warnings;
        REQUIRE(g.open(warnings).ok());
        REQUIRE(warnings.size() == 1);
        CHECK(warnings[0].find("status LED: gpio gpiochip9:0: no such chip; running without it") != std::string::npos);
        CHECK_FALSE(g.has_led());
        g.update_led(CalState::Calibrating, false, 0);  // harmless
    }
    o.required = true;
    GpioController g(o, fake);
    std::vector<std::string> warnings;
    auto st = g.open(warnings);
    REQUIRE_FALSE(st.ok());
    CHECK(st.error().message.find("gpio-required") != std::string::npos);
    o.led = "gpiochip0:x";
    GpioController bad(o, fake);
    CHECK_FALSE(bad.open(warnings).ok());
}

TEST_CASE("the real libgpiod access fails clearly when the chip does not exist", "[gpio]") {
    auto access = make_libgpiod_access("gyrod-test");
    auto out = access->open_output(*parse_gpio_line("gpiochip-none:3"));
    REQUIRE_FALSE(out.ok());
    CHECK(out.error().message.find("gpio gpiochip-none:3: cannot open chip 'gpiochip-none'") != std::string::npos);
    auto in = access->open_input(*parse_gpio_line("NO_SUCH_LINE_NAME"));
    REQUIRE_FALSE(in.ok());
    CHECK(in.error().message.find("NO_SUCH_LINE_NAME") != std::string::npos);
}
