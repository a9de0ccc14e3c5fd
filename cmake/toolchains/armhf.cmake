# Cross-building for Debian armhf (arm-linux-gnueabihf) with Debian multiarch:
# crossbuild-essential-armhf and the :armhf -dev packages (tools/deps --arch armhf).
#   cmake -B build-armhf -DCMAKE_TOOLCHAIN_FILE=cmake/toolchains/armhf.cmake
# Test binaries run under qemu-user (qemu-arm-static), so ctest works in the build tree.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_C_COMPILER arm-linux-gnueabihf-gcc)
set(CMAKE_CXX_COMPILER arm-linux-gnueabihf-g++)
set(CMAKE_LIBRARY_ARCHITECTURE arm-linux-gnueabihf)

# Multiarch keeps the target's libraries beside the host's, under /usr/lib/arm-linux-gnueabihf:
# the target's .pc files only, the arch-independent ones (Eigen, nlohmann) from /usr/share.
set(ENV{PKG_CONFIG_LIBDIR} "/usr/lib/arm-linux-gnueabihf/pkgconfig:/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_SYSROOT_DIR} "")
# Programs (scdoc, the compilers) from the host; libraries and headers for the target.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)

# The loader of the target (/lib/ld-linux-*.so) comes with libc6:armhf, so no -L is needed.
find_program(GYROD_QEMU qemu-arm-static)
if(GYROD_QEMU)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${GYROD_QEMU})
endif()
