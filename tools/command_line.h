// The tools' command lines: CLI11 behind one compiled unit (command_line.cpp).
// Bookworm's CLI11 (2.1) is header-only: the ten tools' objects took 135 s
// to compile with it in the release build, 46 s without (and 11 s for this
// unit), and the ASan and both package builds compile them too.
// The names and their meaning are CLI11's, so its documentation applies.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace CLI {
class App;
class Option;
class Validator;
}  // namespace CLI

namespace gyrod::cli {

// A check of an option's text: an empty string accepts it, else it is the reason.
class Validator {
public:
    Validator(std::function<std::string(std::string&)> check, const std::string& description);
    explicit Validator(std::shared_ptr<const CLI::Validator> impl) : impl_(std::move(impl)) {}
    const CLI::Validator& impl() const { return *impl_; }

private:
    std::shared_ptr<const CLI::Validator> impl_;
};
Validator range(int lo, int hi);
Validator range(double lo, double hi);
Validator positive_number();
Validator is_member(std::vector<std::string> names);

class Option {
public:
    explicit Option(CLI::Option* impl) : impl_(impl) {}
    Option* capture_default_str();
    Option* required();
    Option* check(const Validator& validator);
    Option* delimiter(char separator);
    Option* expected(int count);
    Option* type_name(const std::string& name);

private:
    CLI::Option* impl_;
};

// What parse() found: go on, or stop with exit_code (0 after --help or
// --version; after a usage error, which it printed, CLI11's code).
struct Parsed {
    bool stop = false;
    bool usage_error = false;
    int exit_code = 0;
};

class App {
public:
    explicit App(const std::string& description);
    ~App();
    App(const App&) = delete;
    App& operator=(const App&) = delete;

    // T: bool, the integer types, double, std::string, or a std::vector of int, double or std::string.
    template <class T>
    Option* add_option(const std::string& names, T& value, const std::string& help = "");
    Option* add_flag(const std::string& names, bool& value, const std::string& help);
    App* add_subcommand(const std::string& name, const std::string& description);
    void set_version_flag(const std::string& flag, const std::string& version);
    void require_subcommand(int count);
    void positionals_at_end();

    Parsed parse(int argc, char** argv);
    // The name of the subcommand given (after parse), "" when none was.
    std::string chosen_subcommand() const;

private:
    struct Handles;
    App(CLI::App* impl, Handles* handles);

    std::unique_ptr<CLI::App> owned_;   // the root's; a subcommand's is its parent's
    std::unique_ptr<Handles> handles_;  // the root's: every Option and subcommand handed out
    CLI::App* impl_;
    Handles* shared_;
};

}  // namespace gyrod::cli
