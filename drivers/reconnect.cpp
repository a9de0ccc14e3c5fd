#include "drivers/reconnect.h"

namespace gyrod {

void LinkHealth::fault(const std::string& what, const char* then, LogLevel level) {
    std::lock_guard<std::mutex> lock(mu_);
    if (h_.connected || h_.last_error != what) log_.log(level, "%s; %s", what.c_str(), then);
    h_.connected = false;
    h_.last_error = what;
}

void LinkHealth::waiting(const std::string& what) {
    std::lock_guard<std::mutex> lock(mu_);
    h_.connected = false;
    h_.last_error = what;
}

void LinkHealth::connected(const std::string& how) {
    std::lock_guard<std::mutex> lock(mu_);
    if (!h_.connected) {
        if (ever_connected_) ++h_.reconnects;  // back after a loss, not the first connection
        if (!how.empty()) log_.notice("%s", how.c_str());
    }
    h_.connected = true;
    ever_connected_ = true;
}

void LinkHealth::count_stall() {
    std::lock_guard<std::mutex> lock(mu_);
    ++h_.stalls;
}

void LinkHealth::count_overruns(uint64_t n) {
    std::lock_guard<std::mutex> lock(mu_);
    h_.overruns += n;
}

void LinkHealth::count_time_error() {
    std::lock_guard<std::mutex> lock(mu_);
    ++h_.time_errors;
}

bool LinkHealth::is_connected() const {
    std::lock_guard<std::mutex> lock(mu_);
    return h_.connected;
}

SourceHealth LinkHealth::snapshot() const {
    std::lock_guard<std::mutex> lock(mu_);
    return h_;
}

void LinkHealth::set_subject(const std::string& subject) {
    std::lock_guard<std::mutex> lock(mu_);
    log_.set_subject(subject);
}

}  // namespace gyrod
