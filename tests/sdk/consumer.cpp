// An integrator's program, built against the installed SDK only: connects,
// checks the protocol version, watches N RATE lines, asks for status.
#include <gyrod/client.h>

#include <cstdio>
#include <cstdlib>

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: consumer SOCKET N\n");
        return 2;
    }
    auto client = gyrod::client::Client::connect(argv[1]);
    if (!client.ok()) {
        std::fprintf(stderr, "connect: %s\n", client.error().message.c_str());
        return 1;
    }
    std::printf("library %s, daemon %s, protocol %d\n", gyrod::client::library_version(),
                client->version().release.c_str(), client->version().proto);
    gyrod::client::WatchOptions opt;
    if (auto w = client->watch(opt); !w.ok()) {
        std::fprintf(stderr, "watch: %s\n", w.error().message.c_str());
        return 1;
    }
    const int want = std::atoi(argv[2]);
    int rates = 0;
    while (rates < want) {
        auto item = client->next(3000);
        if (!item.ok()) {
            std::fprintf(stderr, "next: %s\n", item.error().message.c_str());
            return 1;
        }
        if (*item && std::holds_alternative<gyrod::client::Rate>(**item)) ++rates;
    }
    client->unwatch();
    auto st = client->status();
    if (!st.ok() || st->devices.empty()) return 1;
    std::printf("%d RATE lines; device %s is %s\n", rates, st->devices[0].id.c_str(), st->devices[0].state.c_str());
    return 0;
}
