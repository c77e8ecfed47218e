# Packaging tests (issue #10).  Included from tests/CMakeLists.txt.
#
#   test_formats     TUM and g2o-with-vertices round trips (exact to the printed precision), the
#                    heading <-> quaternion round trip over all four quadrants, malformed TUM
#                    lines, and vfslam-solve --tum / --svg on a simulated city
#   package_install  `cmake --install` of this build tree into a temporary prefix: the layout,
#                    then a tiny consumer (tests/package/consumer) built against the installed
#                    tree with find_package(vfslam CONFIG) (vfslam::vfslam and vfslam::shared)
#                    and with pkg-config (shared, and --static); each must solve a 3-node loop
#                    exactly; the installed tools run
#   package_docs     scripts/docs.sh: Doxygen over include/vfslam with no warning, every public
#                    function documenting its errors and memory use (skipped without doxygen)

vfslam_test(test_formats test_formats.c)

# The consumers are built with this build's compiler, compile flags and link flags (CMAKE_C_FLAGS
# and the build type's, CMAKE_EXE_LINKER_FLAGS, and VFSLAM_SANITIZE's): a library built with
# -fsanitize=... in CMAKE_C_FLAGS needs its runtime in whatever links it.
string(TOUPPER "${CMAKE_BUILD_TYPE}" _pkg_type)
set(_pkg_cflags "${CMAKE_C_FLAGS} ${CMAKE_C_FLAGS_${_pkg_type}}")
set(_pkg_ldflags "${CMAKE_EXE_LINKER_FLAGS} ${CMAKE_EXE_LINKER_FLAGS_${_pkg_type}}")
if(VFSLAM_SANITIZE)
  string(APPEND _pkg_cflags " -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all")
  string(APPEND _pkg_ldflags " -fsanitize=address,undefined")
endif()
string(STRIP "${_pkg_cflags}" _pkg_cflags)
string(STRIP "${_pkg_ldflags}" _pkg_ldflags)
get_property(_pkg_languages GLOBAL PROPERTY ENABLED_LANGUAGES)
set(_pkg_cxx "")
if("CXX" IN_LIST _pkg_languages)
  set(_pkg_cxx "${CMAKE_CXX_COMPILER}")
endif()
add_test(NAME package_install
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package/run.sh
          ${CMAKE_BINARY_DIR} ${CMAKE_BINARY_DIR}/tests/package-work ${PROJECT_SOURCE_DIR})
set_tests_properties(package_install PROPERTIES
  TIMEOUT 600
  ENVIRONMENT "VFSLAM_PKG_CC=${CMAKE_C_COMPILER};VFSLAM_PKG_CXX=${_pkg_cxx};VFSLAM_PKG_CFLAGS=${_pkg_cflags};VFSLAM_PKG_LDFLAGS=${_pkg_ldflags};VFSLAM_PKG_LIBDIR=${CMAKE_INSTALL_LIBDIR};VFSLAM_PKG_INCLUDEDIR=${CMAKE_INSTALL_INCLUDEDIR};VFSLAM_PKG_BINDIR=${CMAKE_INSTALL_BINDIR};VFSLAM_PKG_DATADIR=${CMAKE_INSTALL_DATADIR};VFSLAM_PKG_VERSION=${PROJECT_VERSION};VFSLAM_PKG_WITH_LCM=$<TARGET_EXISTS:vfslam-lcm-bridge>")

add_test(NAME package_docs
  COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/docs.sh ${CMAKE_BINARY_DIR}/docs)
set_tests_properties(package_docs PROPERTIES
  SKIP_RETURN_CODE 77
  TIMEOUT 300
  ENVIRONMENT "VFSLAM_DOCS_NO_INSTALL=1")
