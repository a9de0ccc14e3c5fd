// gyrod: the IMU bias daemon. Options come from an optional config file and
// the command line (daemon/config.h); the Daemon does the rest.
#include <cstdio>

#include "daemon/config.h"
#include "daemon/daemon.h"
#include "model/base/log.h"

int main(int argc, char** argv) {
    gyrod::DaemonOptions options;
    gyrod::StartupFlags flags;
    const gyrod::Startup startup = gyrod::parse_command_line(argc, argv, options, flags);
    std::fputs(startup.output.c_str(), stdout);
    std::fputs(startup.error.c_str(), stderr);
    if (!startup.run) return startup.exit_code;

    gyrod::set_log_verbose(flags.verbose);
    gyrod::set_log_debug_categories(flags.debug_categories);
    gyrod::Daemon daemon(options);
    if (auto st = daemon.setup(); !st.ok()) {
        gyrod::Logger("daemon", "").error("startup failed: %s", st.error().message.c_str());
        return 1;
    }
    return daemon.run();
}
