# Cross-compile the core for a Cortex-M4F microcontroller (bare metal, hard-float ABI) with
# Debian's gcc-arm-none-eabi and libnewlib-arm-none-eabi (scripts/firmware.sh installs them,
# builds firmware/ and runs its test image under qemu-system-arm).
#
#   cmake -S firmware -B build-fw -DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-cortex-m4f.cmake
#
# Only the core builds for this target (firmware/CMakeLists.txt: the library without its file
# I/O, GeographicLib's stand-in, VFSLAM_PLATFORM=none); the host's CMakeLists.txt is not meant
# for it (cmocka, LCM, tools).
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_ASM_COMPILER arm-none-eabi-gcc)
set(CMAKE_AR arm-none-eabi-ar)
set(CMAKE_RANLIB arm-none-eabi-ranlib)
# no executable can run during configuration: probe the compiler with a static library
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

# Cortex-M4 with the single-precision FPU (doubles stay in software), Thumb-2, hard-float ABI:
# newlib's thumb/v7e-m+fp/hard multilib
set(VFSLAM_CPU_FLAGS "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16")
set(CMAKE_C_FLAGS_INIT "${VFSLAM_CPU_FLAGS}")
set(CMAKE_ASM_FLAGS_INIT "${VFSLAM_CPU_FLAGS}")
set(CMAKE_EXE_LINKER_FLAGS_INIT "${VFSLAM_CPU_FLAGS}")

# nothing of the host's: the toolchain's own headers and newlib only; programs are the host's
set(CMAKE_FIND_ROOT_PATH /usr/lib/arm-none-eabi)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
