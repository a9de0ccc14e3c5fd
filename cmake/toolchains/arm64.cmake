# Cross-building for Debian arm64 (aarch64-linux-gnu) with Debian multiarch:
# crossbuild-essential-arm64 and the :arm64 -dev packages (tools/deps --arch arm64).
#   cmake -B build-arm64 -DCMAKE_TOOLCHAIN_FILE=cmake/toolchains/arm64.cmake
# Test binaries run natively on an ARM machine, else under qemu-user
# (qemu-aarch64-static), so ctest works in the build tree.
set(GYROD_CROSS_TRIPLE aarch64-linux-gnu)
set(GYROD_CROSS_PROCESSOR aarch64)
set(GYROD_CROSS_QEMU qemu-aarch64-static)
set(GYROD_CROSS_MACHINES "aarch64")
include(${CMAKE_CURRENT_LIST_DIR}/debian-multiarch.cmake)
