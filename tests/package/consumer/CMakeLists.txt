# A robot-software project that uses an installed vfslam (tests/package/run.sh builds it against
# a temporary prefix).  C only on purpose: the package must link without the C++ language, even
# when libvfslam.a holds the GeographicLib adapter.
cmake_minimum_required(VERSION 3.16)
project(vfslam_consumer LANGUAGES C)

find_package(vfslam 0.1 CONFIG REQUIRED)
message(STATUS "vfslam ${vfslam_VERSION} from ${vfslam_DIR}, GeographicLib: ${vfslam_WITH_GEOGRAPHICLIB}")

add_executable(consumer_static consumer.c)
target_link_libraries(consumer_static PRIVATE vfslam::vfslam m) # m: consumer.c calls fmax, atan2
set_target_properties(consumer_static PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(consumer_static PRIVATE -Wall -Wextra -Wpedantic -Werror)

add_executable(consumer_shared consumer.c)
target_link_libraries(consumer_shared PRIVATE vfslam::shared m)
set_target_properties(consumer_shared PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(consumer_shared PRIVATE -Wall -Wextra -Wpedantic -Werror)
