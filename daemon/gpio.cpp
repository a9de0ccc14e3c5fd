#include "daemon/gpio.h"

#include <cerrno>
#include <charconv>
#include <gpiod.hpp>
#include <system_error>
#include <tuple>

namespace gyrod {

Result<GpioLine> parse_gpio_line(const std::string& text) {
    GpioLine l;
    l.text = text;
    std::string_view s = text;
    if (!s.empty() && s.front() == '!') {
        l.active_low = true;
        s.remove_prefix(1);
    }
    if (s.empty()) return make_error(EINVAL, "gpio line '" + text + "': empty");
    const size_t colon = s.rfind(':');
    if (colon == std::string_view::npos) {
        l.name = std::string(s);
        return l;
    }
    l.chip = std::string(s.substr(0, colon));
    const std::string_view off = s.substr(colon + 1);
    auto [p, ec] = std::from_chars(off.data(), off.data() + off.size(), l.offset);
    if (l.chip.empty() || ec != std::errc() || p != off.data() + off.size() || l.offset > 4095)
        return make_error(EINVAL, "gpio line '" + text + "': wants CHIP:OFFSET (gpiochip0:17) or a line name");
    return l;
}

bool Debouncer::press(const GpioEdge& e) {
    const bool quiet = e.t_ns - last_ns_ >= debounce_ns_;
    const bool accepted_press = quiet && e.active && !last_active_;
    if (quiet) {  // an edge that counts; bounce inside the window does not move the state
        last_ns_ = e.t_ns;
        last_active_ = e.active;
    }
    return accepted_press;
}

bool status_led_on(CalState state, bool fault, int64_t now_ns) {
    if (fault) return (now_ns / 250'000'000) % 2 == 0;  // 2 Hz
    return !is_calibrated(state);
}

namespace {
// libgpiod's C++ bindings throw; these adapters turn that into values at the boundary.
class LibgpiodOutput final : public GpioOutput {
public:
    explicit LibgpiodOutput(gpiod::line line) : line_(std::move(line)) {}
    ~LibgpiodOutput() override {
        try {
            line_.set_value(0);
            line_.release();
        } catch (...) {}
    }
    Status set(bool on) override {
        try {
            line_.set_value(on ? 1 : 0);
            return Ok{};
        } catch (const std::exception& e) { return make_error(EIO, std::string("gpio set: ") + e.what()); }
    }

private:
    gpiod::line line_;
};

class LibgpiodInput final : public GpioInput {
public:
    explicit LibgpiodInput(gpiod::line line) : line_(std::move(line)) {}
    ~LibgpiodInput() override {
        try {
            line_.release();
        } catch (...) {}
    }
    int fd() const override {
        try {
            return line_.event_get_fd();
        } catch (...) { return -1; }
    }
    Result<size_t> read_edges(std::span<GpioEdge> out) override {
        size_t n = 0;
        try {
            while (n < out.size() && line_.event_wait(std::chrono::nanoseconds(0))) {
                const gpiod::line_event ev = line_.event_read();
                // The line was requested with the active-low flag, so edges are logical already.
                out[n++] = {ev.event_type == gpiod::line_event::RISING_EDGE, int64_t(ev.timestamp.count())};
            }
        } catch (const std::exception& e) { return make_error(EIO, std::string("gpio event: ") + e.what()); }
        return n;
    }
    Result<bool> level() override {
        try {
            return line_.get_value() != 0;
        } catch (const std::exception& e) { return make_error(EIO, std::string("gpio read: ") + e.what()); }
    }

private:
    gpiod::line line_;
};

class LibgpiodAccess final : public GpioAccess {
public:
    explicit LibgpiodAccess(std::string consumer) : consumer_(std::move(consumer)) {}

    Result<std::unique_ptr<GpioOutput>> open_output(const GpioLine& l) override {
        auto line = find(l);
        if (!line.ok()) return line.error();
        try {
            gpiod::line_request req;
            req.consumer = consumer_;
            req.request_type = gpiod::line_request::DIRECTION_OUTPUT;
            if (l.active_low) req.flags = gpiod::line_request::FLAG_ACTIVE_LOW;
            line->request(req, 0);
        } catch (const std::exception& e) {
            return make_error(EBUSY, "gpio " + l.text + ": cannot drive it: " + e.what());
        }
        return std::unique_ptr<GpioOutput>(std::make_unique<LibgpiodOutput>(std::move(*line)));
    }

    Result<std::unique_ptr<GpioInput>> open_input(const GpioLine& l) override {
        auto line = find(l);
        if (!line.ok()) return line.error();
        try {
            gpiod::line_request req;
            req.consumer = consumer_;
            req.request_type = gpiod::line_request::EVENT_BOTH_EDGES;
            if (l.active_low) req.flags = gpiod::line_request::FLAG_ACTIVE_LOW;
            line->request(req);
        } catch (const std::exception& e) {
            return make_error(EBUSY, "gpio " + l.text + ": cannot watch it: " + e.what());
        }
        return std::unique_ptr<GpioInput>(std::make_unique<LibgpiodInput>(std::move(*line)));
    }

private:
    Result<gpiod::line> find(const GpioLine& l) {
        try {
            if (l.chip.empty()) {
                gpiod::line line = gpiod::find_line(l.name);
                if (!line) return make_error(ENOENT, "gpio line named '" + l.name + "' not found on any chip");
                return line;
            }
            gpiod::chip chip(l.chip);
            if (l.offset >= chip.num_lines())
                return make_error(ENOENT, "gpio " + l.text + ": " + l.chip + " has only " +
                                              std::to_string(chip.num_lines()) + " lines");
            return chip.get_line(l.offset);
        } catch (const std::system_error& e) {
            return make_error(e.code().value() ? e.code().value() : ENOENT,
                              "gpio " + l.text + ": cannot open chip '" + l.chip + "': " + e.what());
        } catch (const std::exception& e) { return make_error(ENOENT, "gpio " + l.text + ": " + e.what()); }
    }
    std::string consumer_;
};
}  // namespace

std::unique_ptr<GpioAccess> make_libgpiod_access(const std::string& consumer) {
    return std::make_unique<LibgpiodAccess>(consumer);
}

GpioController::GpioController(GpioOptions options, GpioAccess& access)
    : opt_(std::move(options)), access_(access), debouncer_(int64_t(opt_.debounce_s * 1e9)) {}

Status GpioController::open(std::vector<std::string>& warnings) {
    auto fail = [&](const Error& e, const char* role) -> Status {
        const std::string msg = std::string(role) + ": " + e.message;
        if (opt_.required) return make_error(e.code, msg + " (gpio-required is set)");
        warnings.push_back(msg + "; running without it");
        return Ok{};
    };
    if (!opt_.led.empty()) {
        auto l = parse_gpio_line(opt_.led);
        if (!l.ok()) return l.error();  // a malformed line is a configuration error, always
        auto o = access_.open_output(*l);
        if (!o.ok()) {
            if (auto st = fail(o.error(), "status LED"); !st.ok()) return st;
        } else {
            led_ = std::move(*o);
        }
    }
    for (auto [text, role, slot] : {std::tuple{&opt_.button, "recalibrate button", &button_},
                                    std::tuple{&opt_.stationary, "stationary input", &stationary_}}) {
        if (text->empty()) continue;
        auto l = parse_gpio_line(*text);
        if (!l.ok()) return l.error();
        auto in = access_.open_input(*l);
        if (!in.ok()) {
            if (auto st = fail(in.error(), role); !st.ok()) return st;
        } else {
            *slot = std::move(*in);
        }
    }
    return Ok{};
}

bool GpioController::on_button() {
    if (!button_) return false;
    bool pressed = false;
    GpioEdge edges[16];
    auto n = button_->read_edges(edges);
    if (!n.ok()) return false;
    for (size_t i = 0; i < *n; ++i) pressed |= debouncer_.press(edges[i]);
    return pressed;
}

std::optional<int> GpioController::stationary_hint_now() {
    if (!stationary_) return std::nullopt;
    GpioEdge edges[16];
    auto n = stationary_->read_edges(edges);  // drain; the level decides
    (void)n;
    auto level = stationary_->level();
    if (!level.ok()) return std::nullopt;
    return stationary_hint(*level);
}

void GpioController::update_led(CalState state, bool fault, int64_t now_ns) {
    if (!led_) return;
    const bool on = status_led_on(state, fault, now_ns);
    if (have_led_state_ && on == led_state_) return;
    if (led_->set(on).ok()) {
        led_state_ = on;
        have_led_state_ = true;
    }
}

}  // namespace gyrod
