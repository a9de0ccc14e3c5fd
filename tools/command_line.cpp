#include "tools/command_line.h"

#include <CLI/CLI.hpp>
#include <cstdint>
#include <deque>

namespace gyrod::cli {

Validator::Validator(std::function<std::string(std::string&)> check, const std::string& description)
    : impl_(std::make_shared<const CLI::Validator>(std::move(check), description)) {}

Validator range(int lo, int hi) { return Validator(std::make_shared<const CLI::Range>(lo, hi)); }
Validator range(double lo, double hi) { return Validator(std::make_shared<const CLI::Range>(lo, hi)); }
Validator positive_number() { return Validator(std::make_shared<const CLI::Validator>(CLI::PositiveNumber)); }
Validator is_member(std::vector<std::string> names) {
    return Validator(std::make_shared<const CLI::IsMember>(std::move(names)));
}

Option* Option::capture_default_str() {
    impl_->capture_default_str();
    return this;
}
Option* Option::required() {
    impl_->required();
    return this;
}
Option* Option::check(const Validator& validator) {
    impl_->check(validator.impl());
    return this;
}
Option* Option::delimiter(char separator) {
    impl_->delimiter(separator);
    return this;
}
Option* Option::expected(int count) {
    impl_->expected(count);
    return this;
}
Option* Option::type_name(const std::string& name) {
    impl_->type_name(name);
    return this;
}

// Deques: what was handed out keeps its address.
struct App::Handles {
    std::deque<Option> options;
    std::deque<std::unique_ptr<App>> subcommands;
};

App::App(const std::string& description)
    : owned_(std::make_unique<CLI::App>(description)),
      handles_(std::make_unique<Handles>()),
      impl_(owned_.get()),
      shared_(handles_.get()) {}
App::App(CLI::App* impl, Handles* handles) : impl_(impl), shared_(handles) {}
App::~App() = default;

template <class T>
Option* App::add_option(const std::string& names, T& value, const std::string& help) {
    return &shared_->options.emplace_back(impl_->add_option(names, value, help));
}
template Option* App::add_option(const std::string&, bool&, const std::string&);
template Option* App::add_option(const std::string&, int&, const std::string&);
template Option* App::add_option(const std::string&, unsigned&, const std::string&);
template Option* App::add_option(const std::string&, long&, const std::string&);
template Option* App::add_option(const std::string&, unsigned long&, const std::string&);
template Option* App::add_option(const std::string&, long long&, const std::string&);
template Option* App::add_option(const std::string&, unsigned long long&, const std::string&);
template Option* App::add_option(const std::string&, double&, const std::string&);
template Option* App::add_option(const std::string&, std::string&, const std::string&);
template Option* App::add_option(const std::string&, std::vector<int>&, const std::string&);
template Option* App::add_option(const std::string&, std::vector<double>&, const std::string&);
template Option* App::add_option(const std::string&, std::vector<std::string>&, const std::string&);

Option* App::add_flag(const std::string& names, bool& value, const std::string& help) {
    return &shared_->options.emplace_back(impl_->add_flag(names, value, help));
}

App* App::add_subcommand(const std::string& name, const std::string& description) {
    // App's constructor for a subcommand is private: no make_unique.
    return shared_->subcommands.emplace_back(new App(impl_->add_subcommand(name, description), shared_)).get();
}

void App::set_version_flag(const std::string& flag, const std::string& version) {
    impl_->set_version_flag(flag, version);
}
void App::require_subcommand(int count) { impl_->require_subcommand(count); }
void App::positionals_at_end() { impl_->positionals_at_end(); }

Parsed App::parse(int argc, char** argv) {
    try {
        impl_->parse(argc, argv);
        return {};
    } catch (const CLI::Success& e) {  // --help, --version
        return {true, false, impl_->exit(e)};
    } catch (const CLI::ParseError& e) { return {true, true, impl_->exit(e)}; }
}

std::string App::chosen_subcommand() const {
    const auto chosen = impl_->get_subcommands();
    return chosen.empty() ? std::string() : chosen.front()->get_name();
}

}  // namespace gyrod::cli
