# Shared by the per-architecture toolchain files (arm64.cmake, armhf.cmake):
# Debian multiarch cross-building with GYROD_CROSS_TRIPLE, GYROD_CROSS_PROCESSOR,
# GYROD_CROSS_QEMU and GYROD_CROSS_MACHINES (the `uname -m` patterns of the
# machines that run the target's programs natively) set by the includer.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR ${GYROD_CROSS_PROCESSOR})
set(CMAKE_C_COMPILER ${GYROD_CROSS_TRIPLE}-gcc)
set(CMAKE_CXX_COMPILER ${GYROD_CROSS_TRIPLE}-g++)
set(CMAKE_LIBRARY_ARCHITECTURE ${GYROD_CROSS_TRIPLE})

# Multiarch keeps the target's libraries beside the host's, under /usr/lib/TRIPLE:
# the target's .pc files only, the arch-independent ones (Eigen, nlohmann) from /usr/share.
set(ENV{PKG_CONFIG_LIBDIR} "/usr/lib/${GYROD_CROSS_TRIPLE}/pkgconfig:/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_SYSROOT_DIR} "")
# Programs (scdoc, the compilers) from the host; libraries and headers for the target.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)

# The target's loader (/lib/ld-linux-*.so) comes with its libc6, so no -L is needed.
# The top-level CMakeLists.txt wraps it in target-run (cmake/target-run.in).
find_program(GYROD_QEMU ${GYROD_CROSS_QEMU})
if(GYROD_QEMU)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${GYROD_QEMU})
endif()
