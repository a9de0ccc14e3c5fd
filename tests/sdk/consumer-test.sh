#!/usr/bin/env bash
# The installed SDK as an integrator uses it: `cmake --install` into a
# DESTDIR of its own, then a small program built against only what was
# installed there, once with pkg-config and once with find_package(), each
# reading RATE lines from a real gyrod. Also: the library exports the public
# API only, under its soname and symbol version.
#   consumer-test.sh BUILD_DIR          exit 0 passed, 1 failed, 77 skipped
set -euo pipefail
build=$(realpath "$1")
here=$(cd "$(dirname "$0")" && pwd)
for tool in pkg-config c++ cmake nm objdump c++filt; do
  command -v "$tool" >/dev/null || { echo "SKIPPED: $tool is not installed"; exit 77; }
done
work=$(mktemp -d /tmp/gyrod-sdk.XXXXXX)
gyrod_pid=
cleanup() {
  [[ -n "$gyrod_pid" ]] && kill "$gyrod_pid" 2>/dev/null && wait "$gyrod_pid" 2>/dev/null
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAILED: $*"; exit 1; }

DESTDIR=$work/root cmake --install "$build" >/dev/null
prefix=$(sed -n 's/^prefix=//p' "$build/daemon/gyrod-client.pc")
libdir=$(find "$work/root$prefix" -name 'libgyrod-client.so.1' -printf '%h\n' | head -1)
[[ -n "$libdir" ]] || fail "libgyrod-client.so.1 is not installed"
export PKG_CONFIG_SYSROOT_DIR=$work/root PKG_CONFIG_PATH=$libdir/pkgconfig PKG_CONFIG_LIBDIR=$libdir/pkgconfig

# The library: soname, one symbol version, nothing exported but gyrod::client.
soname=$(objdump -p "$libdir/libgyrod-client.so.1" | awk '$1 == "SONAME" {print $2}')
[[ "$soname" == libgyrod-client.so.1 ]] || fail "soname is '$soname'"
exported=$(nm -D --defined-only "$libdir/libgyrod-client.so.1" | awk '{print $3}' | c++filt)
others=$(grep -v -e '^gyrod::client::' -e '^typeinfo.* for gyrod::client::' -e '^vtable for gyrod::client::' \
  -e '^GYROD_CLIENT_1$' <<<"$exported" || true)
[[ -z "$others" ]] || fail "symbols outside gyrod::client are exported: $others"
echo "ok: libgyrod-client.so.1 exports $(wc -l <<<"$exported") symbols, all gyrod::client (version GYROD_CLIENT_1)"
# The public headers stand alone: nothing of the source tree.
if grep -rhn '#include "' "$work/root$prefix/include/gyrod"; then fail "installed headers include internal headers"; fi
echo "ok: the installed headers include no internal header"

# A real gyrod to read from.
"$build/daemon/gyrod" --config /dev/null --source sim:seed=31 --socket "$work/s" --state-dir "$work/state" \
  >"$work/gyrod.log" 2>&1 &
gyrod_pid=$!
for _ in $(seq 100); do [[ -S "$work/s" ]] && break; sleep 0.05; done
[[ -S "$work/s" ]] || { cat "$work/gyrod.log"; fail "gyrod did not start"; }

# pkg-config
read -r -a flags <<<"$(pkg-config --cflags --libs gyrod-client)"
c++ -std=c++20 -Wall -Wextra -Werror "$here/consumer.cpp" "${flags[@]}" -o "$work/consumer-pc"
out=$(LD_LIBRARY_PATH=$libdir "$work/consumer-pc" "$work/s" 200) || fail "the pkg-config consumer: $out"
echo "ok: built with pkg-config ($(pkg-config --modversion gyrod-client)): $out" | tr '\n' ' '
echo
# Nothing from the build tree leaked in: the consumer runs on the installed library.
# (ldd's output is taken whole first: with pipefail, `ldd | grep -q` fails at random
# when grep's early exit hands ldd a SIGPIPE.)
libs=$(ldd "$work/consumer-pc")
grep -q "$build" <<<"$libs" && fail "the consumer links the build tree's library"
libs=$(LD_LIBRARY_PATH=$libdir ldd "$work/consumer-pc")
grep -q "$libdir/libgyrod-client.so.1" <<<"$libs" || fail "the consumer does not use the installed library: $libs"

# CMake find_package
cmake -S "$here" -B "$work/cmake-build" -G Ninja -DCMAKE_PREFIX_PATH="$work/root$prefix" \
  -DCMAKE_FIND_ROOT_PATH="$work/root" >"$work/cmake.log" 2>&1 || { cat "$work/cmake.log"; fail "configure"; }
cmake --build "$work/cmake-build" >>"$work/cmake.log" 2>&1 || { cat "$work/cmake.log"; fail "build"; }
out=$(LD_LIBRARY_PATH=$libdir "$work/cmake-build/consumer" "$work/s" 200) || fail "the CMake consumer: $out"
echo "ok: built with find_package(gyrod-client): $out" | tr '\n' ' '
echo
echo "PASSED"
