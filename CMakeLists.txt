cmake_minimum_required(VERSION 3.20)
project(vfslam VERSION 0.1.0 LANGUAGES C)

# Options: the core library needs only CXSparse; everything else is optional.
option(VFSLAM_WITH_GEOGRAPHICLIB "Convert GPS latitude/longitude with GeographicLib (C++)" ON)
option(VFSLAM_WITH_LCM "Build the LCM bridge, its message types and examples" ON)
option(VFSLAM_BUILD_TESTS "Build the cmocka test suite" ON)
option(VFSLAM_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(VFSLAM_PYTHON "Build the Python extension module (pip install ./python turns it on)" OFF)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

set(VFSLAM_WARNINGS -Wall -Wextra -Wpedantic -Werror)
if(VFSLAM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

# --- CXSparse (Debian: libsuitesparse-dev); no CMake package, so find it by hand ---------------
find_path(CXSPARSE_INCLUDE_DIR cs.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CXSPARSE_LIBRARY cxsparse REQUIRED)
add_library(vfslam_cxsparse INTERFACE)
target_include_directories(vfslam_cxsparse INTERFACE ${CXSPARSE_INCLUDE_DIR})
target_link_libraries(vfslam_cxsparse INTERFACE ${CXSPARSE_LIBRARY})

# --- the library's sources: listed once, here -------------------------------------------------
# libvfslam.a (below), libvfslam.so (cmake/install.cmake), the fuzzers and the cross builds all
# build this one list.  By layer, lowest first (DESIGN.md "Layers"; scripts/layers.sh checks that
# no file includes from a layer above its own).
set(VFSLAM_SOURCES
  src/core/error.c src/core/format.c src/core/heap.c src/core/scratch.c
  src/core/se2.c src/core/chi2.c
  src/linalg/real_expand.c src/linalg/qr.c src/linalg/lsq.c src/linalg/cholesky.c
  src/linalg/block_cholesky.c src/linalg/predict.c
  src/equations/triangles.c src/equations/weights.c src/equations/gps.c
  src/post/scale.c src/post/frames.c src/post/georef.c
  src/outliers/cycle.c src/outliers/paths.c src/outliers/connect.c src/outliers/recheck.c
  src/outliers/status.c
  src/solve/stage.c src/solve/memory.c src/solve/plan.c src/solve/component.c src/solve/normal_equations.c src/solve/seed.c
  src/solve/decoupled.c src/solve/polish.c src/solve/robust.c src/solve/certify.c src/solve/certify_check.c
  src/solve/certify_escape.c src/solve/solve.c
  src/ingest/arena.c src/ingest/graph.c
  src/io/g2o_read.c src/io/g2o_write.c src/io/tum.c)

# --- the platform under the core (src/platform/platform.h): posix on hosts, none on bare metal --
set(VFSLAM_PLATFORM posix CACHE STRING "the core's platform: posix (CLOCK_MONOTONIC) or none (bare metal)")
set_property(CACHE VFSLAM_PLATFORM PROPERTY STRINGS posix none)
if(NOT VFSLAM_PLATFORM MATCHES "^(posix|none)$")
  message(FATAL_ERROR "VFSLAM_PLATFORM must be posix or none, not ${VFSLAM_PLATFORM}")
endif()
list(APPEND VFSLAM_SOURCES src/platform/clock_${VFSLAM_PLATFORM}.c)

# --- GeographicLib adapter (C++ behind a C interface), or its stand-in ------------------------
if(VFSLAM_WITH_GEOGRAPHICLIB)
  list(APPEND CMAKE_MODULE_PATH /usr/share/cmake/geographiclib)
  find_package(GeographicLib QUIET)
  if(GeographicLib_FOUND)
    enable_language(CXX)
    list(APPEND VFSLAM_SOURCES src/geo/geo_geographiclib.cpp)
    set_source_files_properties(src/geo/geo_geographiclib.cpp PROPERTIES COMPILE_OPTIONS "-Wall;-Wextra;-Werror")
  else()
    message(WARNING "GeographicLib not found: GPS fixes must be given in local east/north metres")
    set(VFSLAM_WITH_GEOGRAPHICLIB OFF)
  endif()
endif()
if(NOT VFSLAM_WITH_GEOGRAPHICLIB)
  list(APPEND VFSLAM_SOURCES src/geo/geo_none.c)
endif()

# --- the static library ------------------------------------------------------------------------
add_library(vfslam STATIC ${VFSLAM_SOURCES})
target_include_directories(vfslam PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_options(vfslam PRIVATE ${VFSLAM_WARNINGS})
target_link_libraries(vfslam PUBLIC vfslam_cxsparse m)
set_target_properties(vfslam PROPERTIES POSITION_INDEPENDENT_CODE ON)
if(VFSLAM_WITH_GEOGRAPHICLIB)
  target_include_directories(vfslam PRIVATE ${GeographicLib_INCLUDE_DIRS})
  target_link_libraries(vfslam PUBLIC ${GeographicLib_LIBRARIES})
  target_compile_definitions(vfslam PUBLIC VFSLAM_HAVE_GEOGRAPHICLIB=1)
endif()

# --- the simulator: the project's own data, used by tests, tools, bench and the demo ---------
add_library(vfslam_sim STATIC src/sim/sim.c)
target_link_libraries(vfslam_sim PUBLIC vfslam)
target_include_directories(vfslam_sim PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_options(vfslam_sim PRIVATE ${VFSLAM_WARNINGS})

# --- command-line tools ---------------------------------------------------------------------
add_library(vfslam_heapmeter STATIC tools/heap_meter.c)
target_compile_options(vfslam_heapmeter PRIVATE ${VFSLAM_WARNINGS})
target_include_directories(vfslam_heapmeter PUBLIC tools)

add_executable(vfslam-solve tools/vfslam_solve.c tools/svg.c)
target_link_libraries(vfslam-solve PRIVATE vfslam vfslam_heapmeter)
target_compile_options(vfslam-solve PRIVATE ${VFSLAM_WARNINGS})
add_executable(vfslam-sim tools/vfslam_sim.c)
target_link_libraries(vfslam-sim PRIVATE vfslam_sim)
target_compile_options(vfslam-sim PRIVATE ${VFSLAM_WARNINGS})

# Areas with their own CMake fragment (their tools and tests; the library's sources are above).
if(VFSLAM_WITH_LCM)
  include(cmake/lcm.cmake)
endif()
include(examples/examples.cmake)
include(fuzz/fuzz.cmake)
include(cmake/install.cmake)
if(VFSLAM_PYTHON)
  include(python/python.cmake)
endif()

if(VFSLAM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
