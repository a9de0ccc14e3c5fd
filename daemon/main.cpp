// gyrod: the IMU bias daemon. Options come from an optional config file and
// the command line (daemon/config.h); the Daemon does the rest. Nothing may
// reach an uncaught exception: a last catch turns one into an error exit.
#include <cstdio>
#include <exception>

#include "daemon/config.h"
#include "daemon/daemon.h"
#include "daemon/systemd.h"
#include "model/base/log.h"

int main(int argc, char** argv) {
    const gyrod::Logger log("daemon", "");
    try {
        gyrod::DaemonOptions options;
        gyrod::StartupFlags flags;
        const gyrod::ConfigSource config = gyrod::config_source(argc, argv);
        const gyrod::Startup startup = gyrod::load_options(config, options, flags);
        std::fputs(startup.output.c_str(), stdout);
        std::fputs(startup.error.c_str(), stderr);
        if (!startup.run) return startup.exit_code;

        gyrod::set_log_verbose(flags.verbose);
        gyrod::set_log_debug_categories(flags.debug_categories);
        gyrod::systemd::log_to_journal_natively();
        gyrod::Daemon daemon(options, config, startup.settings);
        if (auto st = daemon.setup(); !st.ok()) {
            log.error("startup failed: %s", st.error().message.c_str());
            return 1;
        }
        return daemon.run();
    } catch (const std::exception& e) {
        log.error("internal error: %s", e.what());
        return 70;  // EX_SOFTWARE
    }
}
