// Runtime faults as values: an errno-style code plus a human message.
// Exceptions stop at startup and config boundaries; this is what crosses modules.
#pragma once
#include <cassert>
#include <cstring>
#include <string>
#include <utility>
#include <variant>

namespace gyrod {

struct Error {
    int code = 0;         // errno value (EINVAL, EIO, ETIMEDOUT, ...)
    std::string message;  // says what failed and names the offending part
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

inline Error make_error(int code, std::string message) { return Error{code, std::move(message)}; }
// The same code with context in front: "iio: bmi160: " + "in_anglvel_scale: ...".
inline Error with_context(const Error& e, const std::string& context) { return Error{e.code, context + e.message}; }
// An errno failure of `what`: "what: strerror(errno)".
inline Error errno_error(const std::string& what, int code) { return Error{code, what + ": " + std::strerror(code)}; }

}  // namespace gyrod
