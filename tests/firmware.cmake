# The core on a microcontroller (issue #17).  Included from tests/CMakeLists.txt.
#
#   firmware_qemu   scripts/firmware.sh --test: the core built for a Cortex-M4F
#                   (cmake/toolchain-cortex-m4f.cmake, firmware/), with CXSparse from Debian's
#                   source tarball (downloaded once into this build's firmware/_deps), and its
#                   test image run under qemu-system-arm -machine mps2-an386: a streamed
#                   64-keyframe graph recovered exactly, a full arena refused, an exhausted heap
#                   survived, the error path's stack measured, no printf code linked.  Skipped
#                   (exit 77) only when gcc-arm-none-eabi, libnewlib-arm-none-eabi or
#                   qemu-system-arm is missing: a failure under CI=true.
add_test(NAME firmware_qemu COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/firmware.sh --test)
set_tests_properties(firmware_qemu PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 PROCESSORS 2
  ENVIRONMENT "FIRMWARE_BUILD_DIR=${CMAKE_BINARY_DIR}/firmware")
