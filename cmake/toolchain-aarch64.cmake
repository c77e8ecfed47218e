# Cross-compile for 64-bit ARM Linux with Debian's cross toolchain and multiarch libraries
# (scripts/cross-aarch64.sh installs them and runs the tests under qemu-aarch64).
#
#   cmake -S . -B build-aarch64 -DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-aarch64.cmake \
#         -DVFSLAM_WITH_LCM=OFF -DVFSLAM_WITH_GEOGRAPHICLIB=OFF
#
# Debian: gcc-aarch64-linux-gnu (the compiler, its sysroot /usr/aarch64-linux-gnu), and the :arm64
# dev packages (libsuitesparse-dev:arm64, libcmocka-dev:arm64) after dpkg --add-architecture arm64:
# their headers are in /usr/include (shared with the host), their libraries and CMake configs in
# /usr/lib/aarch64-linux-gnu.  ctest runs the test executables through qemu-aarch64 with the
# target's loader and libc from /usr/aarch64-linux-gnu (QEMU_LD_PREFIX).
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

set(VFSLAM_CROSS_TRIPLE aarch64-linux-gnu)
set(CMAKE_C_COMPILER ${VFSLAM_CROSS_TRIPLE}-gcc)
set(CMAKE_CXX_COMPILER ${VFSLAM_CROSS_TRIPLE}-g++)

# Debian multiarch: the target's libraries are in /usr/lib/aarch64-linux-gnu, its CMake package
# configs in /usr/lib/aarch64-linux-gnu/cmake, its headers in /usr/include with the host's.  With
# CMAKE_LIBRARY_ARCHITECTURE set, find_library and find_package search <prefix>/lib/aarch64-linux-gnu
# first; the host's own libraries sit in lib/x86_64-linux-gnu, which is then never searched.  No
# CMAKE_FIND_ROOT_PATH: the multiarch layout is not a sysroot.  Programs (lcm-gen) are the host's.
set(CMAKE_LIBRARY_ARCHITECTURE ${VFSLAM_CROSS_TRIPLE})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)

# ctest (and add_custom_command) run target executables through qemu-user
find_program(VFSLAM_QEMU_AARCH64 qemu-aarch64)
if(VFSLAM_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${VFSLAM_QEMU_AARCH64};-L;/usr/${VFSLAM_CROSS_TRIPLE})
endif()
