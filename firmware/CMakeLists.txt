# The firmware build of the core: the library's sources for a Cortex-M4F (bare metal), CXSparse's
# real/int routines from Debian's own source tarball, and a test image for QEMU's mps2-an386.
#
#   cmake -S firmware -B build-fw -DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-cortex-m4f.cmake
#   cmake --build build-fw -j2
#   qemu-system-arm -machine mps2-an386 -nographic -semihosting-config enable=on,target=native \
#       -icount shift=0 -kernel build-fw/vfslam-fw-test.elf
#
# scripts/firmware.sh does all of it (and installs the Debian packages); ctest runs it as
# firmware_qemu (tests/firmware.cmake).
cmake_minimum_required(VERSION 3.20)
project(vfslam_firmware LANGUAGES C)

if(NOT CMAKE_C_COMPILER_ID STREQUAL "GNU" OR NOT CMAKE_SYSTEM_NAME STREQUAL "Generic")
  message(FATAL_ERROR "firmware/: configure with -DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-cortex-m4f.cmake")
endif()

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
get_filename_component(VFSLAM_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/.. ABSOLUTE)
# the toolchain's CPU flags are CMAKE_C_FLAGS_INIT, which a CMAKE_C_FLAGS given on the command line
# replaces: so every target gets them here as well
separate_arguments(_cpu_flags UNIX_COMMAND "${VFSLAM_CPU_FLAGS}")
add_compile_options(${_cpu_flags})
add_link_options(${_cpu_flags})

# --- the core's sources: the root CMakeLists.txt's VFSLAM_SOURCES, read from there (the list is
# kept in one place), less the file I/O (src/io/: stdio), with the bare-metal platform and
# GeographicLib's stand-in ---------------------------------------------------------------------
file(READ ${VFSLAM_ROOT}/CMakeLists.txt _root)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${VFSLAM_ROOT}/CMakeLists.txt)
if(NOT _root MATCHES "set\\(VFSLAM_SOURCES([^)]*)\\)")
  message(FATAL_ERROR "firmware/: no set(VFSLAM_SOURCES ...) in ${VFSLAM_ROOT}/CMakeLists.txt")
endif()
string(REGEX REPLACE "[ \t\r\n]+" ";" _sources "${CMAKE_MATCH_1}")
list(FILTER _sources INCLUDE REGEX "^src/.*\\.c$")
list(FILTER _sources EXCLUDE REGEX "^src/io/")
set(VFSLAM_PLATFORM none CACHE STRING "the core's platform: none (bare metal) is the only one here")
if(NOT VFSLAM_PLATFORM STREQUAL "none")
  message(FATAL_ERROR "firmware/: VFSLAM_PLATFORM must be none, not ${VFSLAM_PLATFORM}")
endif()
list(APPEND _sources src/platform/clock_${VFSLAM_PLATFORM}.c src/geo/geo_none.c)
set(VFSLAM_CORE_SOURCES)
foreach(f ${_sources})
  list(APPEND VFSLAM_CORE_SOURCES ${VFSLAM_ROOT}/${f})
endforeach()
list(LENGTH VFSLAM_CORE_SOURCES _n)
message(STATUS "firmware: ${_n} core sources")

# --- CXSparse: Debian's source tarball of SuiteSparse, pinned, downloaded once into the build
# directory; only CXSparse (and the one SuiteSparse_config header its cs.h includes) is extracted.
# Never kept in the repository.  VFSLAM_SUITESPARSE_TARBALL may name a local copy instead. ------
set(VFSLAM_SUITESPARSE_URL
    "http://deb.debian.org/debian/pool/main/s/suitesparse/suitesparse_5.12.0+dfsg.orig.tar.xz"
    CACHE STRING "Debian's SuiteSparse source tarball")
set(VFSLAM_SUITESPARSE_SHA256 "bb106c43049138c19675cd70322e72ff8e4fd8bdcab3a096307fd78488913faf")
set(VFSLAM_SUITESPARSE_TARBALL "" CACHE FILEPATH "a local copy of the tarball (else downloaded)")
set(_deps ${CMAKE_BINARY_DIR}/_deps)
set(_tarball ${_deps}/suitesparse_5.12.0+dfsg.orig.tar.xz)
if(VFSLAM_SUITESPARSE_TARBALL)
  set(_tarball ${VFSLAM_SUITESPARSE_TARBALL})
elseif(EXISTS ${_tarball})
  file(SHA256 ${_tarball} _sum)
  if(NOT _sum STREQUAL VFSLAM_SUITESPARSE_SHA256)
    file(REMOVE ${_tarball})
  endif()
endif()
if(NOT EXISTS ${_tarball})
  message(STATUS "firmware: downloading ${VFSLAM_SUITESPARSE_URL}")
  file(DOWNLOAD ${VFSLAM_SUITESPARSE_URL} ${_tarball}.part STATUS _status
       EXPECTED_HASH SHA256=${VFSLAM_SUITESPARSE_SHA256})
  list(GET _status 0 _code)
  if(NOT _code EQUAL 0)
    file(REMOVE ${_tarball}.part)
    message(FATAL_ERROR "firmware: download of ${VFSLAM_SUITESPARSE_URL} failed: ${_status}")
  endif()
  file(RENAME ${_tarball}.part ${_tarball})
endif()
file(SHA256 ${_tarball} _sum)
if(NOT _sum STREQUAL VFSLAM_SUITESPARSE_SHA256)
  message(FATAL_ERROR "firmware: ${_tarball} has sha256 ${_sum}, not ${VFSLAM_SUITESPARSE_SHA256}")
endif()
set(_ss ${_deps}/SuiteSparse-5.12.0)
if(NOT EXISTS ${_ss}/CXSparse/Include/cs.h OR NOT EXISTS ${_ss}/SuiteSparse_config/SuiteSparse_config.h)
  file(ARCHIVE_EXTRACT INPUT ${_tarball} DESTINATION ${_deps}
       PATTERNS SuiteSparse-5.12.0/CXSparse/Source SuiteSparse-5.12.0/CXSparse/Include
                SuiteSparse-5.12.0/CXSparse/Doc/License.txt
                SuiteSparse-5.12.0/SuiteSparse_config/SuiteSparse_config.h)
endif()

# The routines the core calls (grep cs_di_ src/) and what they call: the plain sources, compiled
# without CS_LONG and CS_COMPLEX, are the double/int (cs_di_*) variant.  CXSparse's allocations
# go to newlib's malloc.
set(_cs_files add amd compress counts cumsum dupl entry etree fkeep gaxpy happly house ipvec leaf
    malloc multiply permute pinv post pvec qr scatter schol sqr symperm tdfs transpose usolve util)
set(_cs_sources)
foreach(f ${_cs_files})
  list(APPEND _cs_sources ${_ss}/CXSparse/Source/cs_${f}.c)
endforeach()
add_library(vfslam_cxsparse_di STATIC ${_cs_sources})
target_include_directories(vfslam_cxsparse_di SYSTEM PUBLIC ${_ss}/CXSparse/Include ${_ss}/SuiteSparse_config)
# the core needs no complex type from cs.h; CXSparse's own code is not held to the project's warnings
target_compile_definitions(vfslam_cxsparse_di PUBLIC NCOMPLEX)
target_compile_options(vfslam_cxsparse_di PRIVATE -ffunction-sections -fdata-sections -w)

# --- the core ----------------------------------------------------------------------------------
add_library(vfslam_core STATIC ${VFSLAM_CORE_SOURCES})
target_include_directories(vfslam_core PUBLIC ${VFSLAM_ROOT}/include PRIVATE ${VFSLAM_ROOT}/src)
target_link_libraries(vfslam_core PUBLIC vfslam_cxsparse_di m)
# Two target-specific allowances, both about types that differ from the host's:
#  - arm-none-eabi's ABI has short enums (an enum as small as its values): the config checks
#    "field < first value" of enums without negative values are then always false (-Wtype-limits);
#    they stay for hosts, where a caller can store any int.
#  - uint32_t is unsigned long here, and the core passes it to %u (core/format.h): the printf
#    format check of vfs_fail is left to the host build (VFS_FORMAT_UNCHECKED).
target_compile_options(vfslam_core PRIVATE -Wall -Wextra -Wpedantic -Werror -Wno-type-limits
                       -ffunction-sections -fdata-sections -fstack-usage)
target_compile_definitions(vfslam_core PRIVATE VFS_FORMAT_UNCHECKED)

# --- the test image ----------------------------------------------------------------------------
add_executable(vfslam-fw-test test_core.c board.c)
set_target_properties(vfslam-fw-test PROPERTIES SUFFIX ".elf")
target_include_directories(vfslam-fw-test PRIVATE ${VFSLAM_ROOT}/src ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(vfslam-fw-test PRIVATE -Wall -Wextra -Wpedantic -Werror -ffunction-sections
                       -fdata-sections -fstack-usage)
target_compile_definitions(vfslam-fw-test PRIVATE VFS_FORMAT_UNCHECKED) # as the core's, above
target_link_libraries(vfslam-fw-test PRIVATE vfslam_core)
# newlib-nano (its malloc over our _sbrk, every call counted by board.c's --wrap functions); no
# crt0: board.c has the vectors and the reset handler
target_link_options(vfslam-fw-test PRIVATE --specs=nano.specs -nostartfiles
                    -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free
                    -T${CMAKE_CURRENT_SOURCE_DIR}/mps2_an386.ld -Wl,--gc-sections
                    -Wl,-Map=${CMAKE_BINARY_DIR}/vfslam-fw-test.map)
set_target_properties(vfslam-fw-test PROPERTIES LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/mps2_an386.ld)
