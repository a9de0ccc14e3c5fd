// GPIO: a status LED, a recalibrate button and a "platform is stationary"
// input (a parking brake, an ignition signal). The hardware sits behind
// GpioAccess (libgpiod v1 C++ bindings in the real one, a fake in tests); the
// behaviour (LED pattern, debouncing, the hint) is pure and unit-tested.
//
// A line is "gpiochip0:17" (chip by name, path or number, then the offset) or
// a line name ("LED_STATUS"); a leading '!' makes it active-low.
#pragma once
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "model/base/result.h"
#include "model/calibrator.h"

namespace gyrod {

struct GpioLine {
    std::string chip;  // "" when found by line name
    unsigned offset = 0;
    std::string name;  // line name, when no chip is given
    bool active_low = false;
    std::string text;  // as configured, for messages
};
Result<GpioLine> parse_gpio_line(const std::string& text);

struct GpioEdge {
    bool active = false;  // the logical level after the edge (active-low applied)
    int64_t t_ns = 0;     // kernel timestamp of the edge
};

class GpioOutput {
public:
    virtual ~GpioOutput() = default;
    virtual Status set(bool on) = 0;
};

class GpioInput {
public:
    virtual ~GpioInput() = default;
    virtual int fd() const = 0;  // readable when edges are queued
    virtual Result<size_t> read_edges(std::span<GpioEdge> out) = 0;
    virtual Result<bool> level() = 0;  // logical level now
};

class GpioAccess {
public:
    virtual ~GpioAccess() = default;
    virtual Result<std::unique_ptr<GpioOutput>> open_output(const GpioLine& line) = 0;
    virtual Result<std::unique_ptr<GpioInput>> open_input(const GpioLine& line) = 0;  // both edges
};

// The real one, through libgpiod 1.6. Errors name the chip and line.
std::unique_ptr<GpioAccess> make_libgpiod_access(const std::string& consumer);

// A press is an active edge at least `debounce_ns` after the last accepted
// edge of either kind; contact bounce in between is ignored.
class Debouncer {
public:
    explicit Debouncer(int64_t debounce_ns) : debounce_ns_(debounce_ns) {}
    bool press(const GpioEdge& e);

private:
    int64_t debounce_ns_;
    int64_t last_ns_ = INT64_MIN / 2;
    bool last_active_ = false;
};

// The status LED: on while calibrating, off once calibrated, blinking at
// 2 Hz on a fault (no data, state not saved).
bool status_led_on(CalState state, bool fault, int64_t now_ns);

// The stationary input: asserted declares the platform still; de-asserted
// forbids calibration (vehicles and boats that are never quite still).
inline int stationary_hint(bool asserted) { return asserted ? +1 : -1; }

struct GpioOptions {
    std::string led;           // status LED line ("" = none)
    std::string button;        // recalibrate button line
    std::string stationary;    // "platform is stationary" input line
    double debounce_s = 0.05;  // button debounce (s)
    bool required = false;     // a missing chip or line is fatal instead of a warning
};

// The three lines and their behaviour, on any GpioAccess.
class GpioController {
public:
    GpioController(GpioOptions options, GpioAccess& access);
    // Opens what is configured. Missing hardware is a warning unless required.
    Status open(std::vector<std::string>& warnings);
    int button_fd() const { return button_ ? button_->fd() : -1; }
    int stationary_fd() const { return stationary_ ? stationary_->fd() : -1; }
    bool on_button();                          // drains edges; true on a debounced press
    std::optional<int> stationary_hint_now();  // drains edges; the hint for the current level
    void update_led(CalState state, bool fault, int64_t now_ns);
    bool has_led() const { return bool(led_); }

private:
    GpioOptions opt_;
    GpioAccess& access_;
    std::unique_ptr<GpioOutput> led_;
    std::unique_ptr<GpioInput> button_, stationary_;
    Debouncer debouncer_;
    bool led_state_ = false, have_led_state_ = false;
};

}  // namespace gyrod
