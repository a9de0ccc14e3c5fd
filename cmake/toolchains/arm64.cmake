# Cross-building for Debian arm64 (aarch64-linux-gnu) with Debian multiarch:
# crossbuild-essential-arm64 and the :arm64 -dev packages (tools/deps --arch arm64).
#   cmake -B build-arm64 -DCMAKE_TOOLCHAIN_FILE=cmake/toolchains/arm64.cmake
# Test binaries run under qemu-user (qemu-aarch64-static), so ctest works in the build tree.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)

# Multiarch keeps the target's libraries beside the host's, under /usr/lib/aarch64-linux-gnu:
# the target's .pc files only, the arch-independent ones (Eigen, nlohmann) from /usr/share.
set(ENV{PKG_CONFIG_LIBDIR} "/usr/lib/aarch64-linux-gnu/pkgconfig:/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_SYSROOT_DIR} "")
# Programs (scdoc, the compilers) from the host; libraries and headers for the target.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)

# The loader of the target (/lib/ld-linux-*.so) comes with libc6:arm64, so no -L is needed.
find_program(GYROD_QEMU qemu-aarch64-static)
if(GYROD_QEMU)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${GYROD_QEMU})
endif()
