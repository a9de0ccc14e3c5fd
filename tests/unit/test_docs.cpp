// Docs that cannot drift: the request table (protocol.h, kCommands) against
// docs/protocol.md, gyrod-protocol(7), the C++ SDK and the Python package; the
// README's limits and the VERSION example against the code.
#include <catch2/catch.hpp>
#include <cctype>
#include <set>
#include <sstream>
#include <string>

#include "daemon/config.h"
#include "daemon/daemon.h"
#include "daemon/options.h"
#include "daemon/protocol.h"
#include "support/test_support.h"

using namespace gyrod;

namespace {
std::string source_file(const std::string& path) {
    const std::string text = test::read_file(std::string(GYROD_SOURCE_DIR) + "/" + path);
    REQUIRE_FALSE(text.empty());
    return text;
}
}  // namespace

TEST_CASE("docs: every request in the table is documented, dispatched once and sent by the clients", "[docs]") {
    const std::string doc = source_file("docs/protocol.md"), man = source_file("docs/man/gyrod-protocol.7.scd"),
                      sdk = source_file("daemon/client.cpp"), python = source_file("daemon/python/gyrod/__init__.py");
    for (const CommandSpec& c : kCommands) {
        const std::string name(c.name);
        INFO(name);
        CHECK(&spec_of(c.cmd) == &c);
        CHECK(c.server_handles != Daemon::handles(c.cmd));  // the server or the daemon, never both or neither
        CHECK(doc.find("| `{\"cmd\":\"" + name + "\"") != std::string::npos);
        CHECK(man.find("*{\"cmd\":\"" + name + "\"}*") != std::string::npos);
        CHECK(command_names().find(name) != std::string::npos);
        if (c.cmd == Command::Version) continue;  // clients read the VERSION line sent at connect
        const bool in_sdk = sdk.find("\"cmd\":\"" + name + "\"") != std::string::npos ||
                            sdk.find("\"cmd\", \"" + name + "\"") != std::string::npos ||
                            sdk.find("device_request(\"" + name + "\"") != std::string::npos;
        CHECK(in_sdk);
        CHECK(python.find("\"cmd\": \"" + name + "\"") != std::string::npos);
    }
    // The example ERROR lists what the parser lists.
    CHECK(doc.find("(" + command_names() + ")") != std::string::npos);
}

TEST_CASE("docs: the README's client limits and VERSION examples are the code's", "[docs]") {
    const std::string readme = source_file("README.md"), doc = source_file("docs/protocol.md");
    const ServerOptions o;
    CHECK(o.max_request_bytes == 65536);
    CHECK(readme.find("Requests over 64 KiB") != std::string::npos);
    CHECK(doc.find("| request line | " + std::to_string(o.max_request_bytes) + " bytes") != std::string::npos);
    CHECK(doc.find("\"proto\":" + std::to_string(kProtocolVersion) + "}") != std::string::npos);
    CHECK(readme.find(" 4 KiB") == std::string::npos);
}

TEST_CASE("docs: every source scheme is in the README's table, in the man page and in --help", "[docs]") {
    const std::string readme = source_file("README.md"), man = source_file("docs/man/gyrod.8.scd");
    DaemonOptions options;
    StartupFlags flags;
    const std::string help = parse_options({}, {"--help"}, options, flags).output;
    CHECK(help.find(source_scheme_list()) != std::string::npos);
    for (const SchemeInfo& s : source_schemes()) {
        const std::string name = std::string(s.name) + ":";
        INFO(name);
        CHECK(readme.find("`" + name) != std::string::npos);
        CHECK(man.find(name) != std::string::npos);
    }
}

namespace docs_test {
// Whether `text` names `key` as a word of its own ("socket", not "socket-group").
bool names(const std::string& text, const std::string& key) {
    const auto word_char = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '-'; };
    for (size_t at = text.find(key); at != std::string::npos; at = text.find(key, at + 1)) {
        const size_t end = at + key.size();
        if ((at == 0 || !word_char(text[at - 1])) && (end == text.size() || !word_char(text[end]))) return true;
    }
    return false;
}
}  // namespace docs_test

TEST_CASE("docs: gyrod.conf(5) says of every key whether a reload applies it, as the code does", "[docs]") {
    const std::string man = source_file("docs/man/gyrod.conf.5.scd");
    const size_t section = man.find("# RELOAD\n");
    REQUIRE(section != std::string::npos);
    const size_t split = man.find("\n\n", man.find("\n\n", section) + 2);
    const size_t end = man.find("\n# ", split);
    REQUIRE(end != std::string::npos);
    const std::string applied = man.substr(section, split - section), at_restart = man.substr(split, end - split);
    for (const OptionRule& r : option_rules()) {
        INFO(r.key);
        const bool live = r.on_reload == OnReload::Live;
        CHECK(docs_test::names(live ? applied : at_restart, r.key));
        CHECK_FALSE(docs_test::names(live ? at_restart : applied, r.key));
    }
}

TEST_CASE("docs: the shipped gyrod.conf shows every key a config file takes, each line valid once uncommented",
          "[docs]") {
    // /etc/gyrod/gyrod.conf is where an operator looks for a setting: each
    // key is there, commented out at its default or as an example, and a
    // line uncommented as it stands (its trailing comment included) parses.
    const std::string sample = source_file("daemon/gyrod.conf");
    std::set<std::string> shown;
    std::string uncommented;
    std::istringstream lines(sample);
    for (std::string line; std::getline(lines, line);) {
        if (line.rfind("# ", 0) == 0) line.erase(0, 2);
        const size_t eq = line.find(" = ");
        if (eq == std::string::npos || eq == 0) continue;
        const std::string key = line.substr(0, eq);
        if (key.find_first_not_of("abcdefghijklmnopqrstuvwxyz0123456789-") != std::string::npos) continue;  // prose
        shown.insert(key);
        uncommented += line + "\n";
    }
    std::set<std::string> keys;
    for (const OptionRule& r : option_rules()) keys.insert(r.key);
    for (const std::string& key : keys) {
        INFO(key);
        CHECK(shown.count(key) == (is_startup_only(key) ? 0u : 1u));
    }
    for (const std::string& key : shown) {
        INFO(key);
        CHECK(keys.count(key) == 1);
    }
    std::vector<std::string> words;
    REQUIRE(parse_config_text(uncommented, "gyrod.conf", words).ok());
    DaemonOptions options;
    StartupFlags flags;
    const Startup s = parse_options(words, {}, options, flags);
    INFO(s.error);
    CHECK(s.run);
    CHECK(options.state.spread_flat_below_noise == false);  // the sample shows the default
}
