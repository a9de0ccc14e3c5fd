# Cross-building for Debian armhf (arm-linux-gnueabihf) with Debian multiarch:
# crossbuild-essential-armhf and the :armhf -dev packages (tools/deps --arch armhf).
#   cmake -B build-armhf -DCMAKE_TOOLCHAIN_FILE=cmake/toolchains/armhf.cmake
# Test binaries run natively on an ARM machine, else under qemu-user
# (qemu-arm-static), so ctest works in the build tree.
set(GYROD_CROSS_TRIPLE arm-linux-gnueabihf)
set(GYROD_CROSS_PROCESSOR arm)
set(GYROD_CROSS_QEMU qemu-arm-static)
set(GYROD_CROSS_MACHINES "armv7l|armv8l")
include(${CMAKE_CURRENT_LIST_DIR}/debian-multiarch.cmake)
