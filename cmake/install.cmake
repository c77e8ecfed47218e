# Packaging (issue #10): `cmake --install` puts the public headers, libvfslam.a and libvfslam.so,
# the simulator library, the tools and the LCM message definitions in place, plus two ways to
# consume them: the CMake package (find_package(vfslam CONFIG) -> vfslam::vfslam) and vfslam.pc.
# Included last from the top-level CMakeLists.txt.
#
#   <prefix>/include/vfslam/{vfslam,io,sim}.h
#   <prefix>/<libdir>/libvfslam.a               vfslam::vfslam   (static: firmware, no rpath)
#   <prefix>/<libdir>/libvfslam.so.0.1.0 (+ soname link .so.0.1, and .so) vfslam::shared
#   <prefix>/<libdir>/libvfslam_sim.a           vfslam::sim      (the simulator, sim.h)
#   <prefix>/<libdir>/cmake/vfslam/             vfslamConfig.cmake, version file, targets
#   <prefix>/<libdir>/pkgconfig/vfslam.pc       pkg-config vfslam (shared; --static for the .a)
#   <prefix>/bin/vfslam-solve, vfslam-sim (and vfslam-lcm-bridge when LCM is built)
#   <prefix>/share/vfslam/lcm_types/*.lcm
#
# The installed package must not carry this machine's paths to CXSparse and GeographicLib:
# the exported interface names two small imported targets, vfslam::cxsparse and
# vfslam::geographiclib, and vfslamConfig.cmake finds the libraries again on the consumer's
# machine and fills them in.  In the build tree the same targets carry the paths found here.

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(VFSLAM_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/vfslam" CACHE STRING
    "Where vfslamConfig.cmake is installed, relative to the prefix")
mark_as_advanced(VFSLAM_INSTALL_CMAKEDIR)

# --- dependencies as exportable targets ---------------------------------------------------
set_target_properties(vfslam_cxsparse PROPERTIES EXPORT_NAME cxsparse)
set_property(TARGET vfslam_cxsparse PROPERTY INTERFACE_INCLUDE_DIRECTORIES
             "$<BUILD_INTERFACE:${CXSPARSE_INCLUDE_DIR}>")
set_property(TARGET vfslam_cxsparse PROPERTY INTERFACE_LINK_LIBRARIES
             "$<BUILD_INTERFACE:${CXSPARSE_LIBRARY}>")

set(_vfslam_export_deps vfslam_cxsparse)
if(VFSLAM_WITH_GEOGRAPHICLIB)
  add_library(vfslam_geographiclib INTERFACE)
  set_target_properties(vfslam_geographiclib PROPERTIES EXPORT_NAME geographiclib)
  target_link_libraries(vfslam_geographiclib INTERFACE "$<BUILD_INTERFACE:${GeographicLib_LIBRARIES}>")
  # vfslam's link interface names the library by path: swap it for the target
  get_target_property(_vfslam_iface vfslam INTERFACE_LINK_LIBRARIES)
  set(_vfslam_swapped "")
  foreach(_l IN LISTS _vfslam_iface)
    if(_l STREQUAL GeographicLib_LIBRARIES)
      set(_l vfslam_geographiclib)
    endif()
    list(APPEND _vfslam_swapped "${_l}")
  endforeach()
  set_property(TARGET vfslam PROPERTY INTERFACE_LINK_LIBRARIES "${_vfslam_swapped}")
  list(APPEND _vfslam_export_deps vfslam_geographiclib)
endif()

# --- libvfslam.so: the same sources as libvfslam.a --------------------------------------------
# Built from VFSLAM_SOURCES, the one list (top-level CMakeLists.txt), with the static target's
# compile settings copied.  SOVERSION follows the 0.x rule: while the major version is 0 every
# minor release may break the ABI, so the soname carries MAJOR.MINOR (libvfslam.so.0.1).
# A build with GeographicLib has a C++ source, so CMake links the .so with the C++ driver and it
# records libstdc++ (and libGeographicLib, libcxsparse, libm) as NEEDED.
if(PROJECT_VERSION_MAJOR EQUAL 0)
  set(_vfslam_soversion ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
else()
  set(_vfslam_soversion ${PROJECT_VERSION_MAJOR})
endif()
function(_vfslam_define_shared)
  add_library(vfslam_shared SHARED ${VFSLAM_SOURCES})
  foreach(_p INCLUDE_DIRECTORIES COMPILE_DEFINITIONS COMPILE_OPTIONS
             INTERFACE_INCLUDE_DIRECTORIES INTERFACE_COMPILE_DEFINITIONS)
    get_target_property(_v vfslam ${_p})
    if(_v)
      set_property(TARGET vfslam_shared PROPERTY ${_p} "${_v}")
    endif()
  endforeach()
  get_target_property(_libs vfslam LINK_LIBRARIES)
  target_link_libraries(vfslam_shared PRIVATE ${_libs})
  set_target_properties(vfslam_shared PROPERTIES
    OUTPUT_NAME vfslam
    EXPORT_NAME shared
    VERSION ${PROJECT_VERSION}
    SOVERSION ${_vfslam_soversion})

  install(TARGETS vfslam vfslam_shared vfslam_sim ${_vfslam_export_deps}
    EXPORT vfslamTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
    INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT vfslamTargets NAMESPACE vfslam:: FILE vfslamTargets.cmake
    DESTINATION ${VFSLAM_INSTALL_CMAKEDIR})
endfunction()
set_target_properties(vfslam_sim PROPERTIES EXPORT_NAME sim)
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL _vfslam_define_shared)

# --- headers, tools, LCM types --------------------------------------------------------------
file(GLOB _vfslam_headers ${PROJECT_SOURCE_DIR}/include/vfslam/*.h)
install(FILES ${_vfslam_headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/vfslam)

set(_vfslam_tools vfslam-solve vfslam-sim)
if(TARGET vfslam-lcm-bridge)
  list(APPEND _vfslam_tools vfslam-lcm-bridge)
endif()
install(TARGETS ${_vfslam_tools} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

file(GLOB _vfslam_lcm_files ${PROJECT_SOURCE_DIR}/lcm_types/*.lcm)
if(_vfslam_lcm_files)
  install(FILES ${_vfslam_lcm_files} DESTINATION ${CMAKE_INSTALL_DATADIR}/vfslam/lcm_types)
endif()

# --- the CMake package ---------------------------------------------------------------------
# Values the config file needs: where this build found its dependencies (as hints only).
get_filename_component(VFSLAM_CXSPARSE_LIBRARY_HINT "${CXSPARSE_LIBRARY}" DIRECTORY)
set(VFSLAM_CXSPARSE_INCLUDE_HINT "${CXSPARSE_INCLUDE_DIR}")
if(VFSLAM_WITH_GEOGRAPHICLIB)
  set(VFSLAM_CONFIG_WITH_GEOGRAPHICLIB 1)
else()
  set(VFSLAM_CONFIG_WITH_GEOGRAPHICLIB 0)
endif()
configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/vfslamConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/vfslamConfig.cmake
  INSTALL_DESTINATION ${VFSLAM_INSTALL_CMAKEDIR}
  PATH_VARS CMAKE_INSTALL_INCLUDEDIR CMAKE_INSTALL_DATADIR)
# 0.x: a minor release may break the API, so only the same minor version is compatible
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/vfslamConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/vfslamConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/vfslamConfigVersion.cmake
        DESTINATION ${VFSLAM_INSTALL_CMAKEDIR})

# --- pkg-config ------------------------------------------------------------------------------
# vfslam.pc names the prefix given to `cmake --install --prefix`, not the configure-time one:
# the template is configured here with everything else, and the prefix is filled in at install
# time (file(INSTALL) honours DESTDIR and the install manifest).
set(VFSLAM_PC_LIBS_PRIVATE "")
if(NOT "${VFSLAM_CXSPARSE_LIBRARY_HINT}" IN_LIST CMAKE_C_IMPLICIT_LINK_DIRECTORIES)
  string(APPEND VFSLAM_PC_LIBS_PRIVATE "-L${VFSLAM_CXSPARSE_LIBRARY_HINT} ")
endif()
string(APPEND VFSLAM_PC_LIBS_PRIVATE "-lcxsparse -lm")
set(VFSLAM_PC_CFLAGS "")
if(VFSLAM_WITH_GEOGRAPHICLIB)
  get_filename_component(_vfslam_geo_dir "${GeographicLib_LIBRARIES}" DIRECTORY)
  if(NOT "${_vfslam_geo_dir}" IN_LIST CMAKE_C_IMPLICIT_LINK_DIRECTORIES)
    string(APPEND VFSLAM_PC_LIBS_PRIVATE " -L${_vfslam_geo_dir}")
  endif()
  # the static library holds a C++ object: a C link needs the C++ runtime by name
  string(APPEND VFSLAM_PC_LIBS_PRIVATE " -lGeographicLib -lstdc++")
  set(VFSLAM_PC_CFLAGS " -DVFSLAM_HAVE_GEOGRAPHICLIB=1")
endif()
if(IS_ABSOLUTE "${CMAKE_INSTALL_LIBDIR}")
  set(VFSLAM_PC_LIBDIR "${CMAKE_INSTALL_LIBDIR}")
else()
  set(VFSLAM_PC_LIBDIR "\${prefix}/${CMAKE_INSTALL_LIBDIR}")
endif()
if(IS_ABSOLUTE "${CMAKE_INSTALL_INCLUDEDIR}")
  set(VFSLAM_PC_INCLUDEDIR "${CMAKE_INSTALL_INCLUDEDIR}")
else()
  set(VFSLAM_PC_INCLUDEDIR "\${prefix}/${CMAKE_INSTALL_INCLUDEDIR}")
endif()
set(VFSLAM_PC_PREFIX "@VFSLAM_PC_PREFIX@") # kept for the install-time pass
configure_file(${CMAKE_CURRENT_LIST_DIR}/vfslam.pc.in ${CMAKE_CURRENT_BINARY_DIR}/vfslam.pc.in @ONLY)
if(IS_ABSOLUTE "${CMAKE_INSTALL_LIBDIR}")
  set(_vfslam_pc_dest "${CMAKE_INSTALL_LIBDIR}/pkgconfig")
else()
  set(_vfslam_pc_dest "\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_LIBDIR}/pkgconfig")
endif()
install(CODE "
  set(VFSLAM_PC_PREFIX \"\${CMAKE_INSTALL_PREFIX}\")
  configure_file(\"${CMAKE_CURRENT_BINARY_DIR}/vfslam.pc.in\" \"${CMAKE_CURRENT_BINARY_DIR}/pc/vfslam.pc\" @ONLY)
  file(INSTALL DESTINATION \"${_vfslam_pc_dest}\"
       TYPE FILE FILES \"${CMAKE_CURRENT_BINARY_DIR}/pc/vfslam.pc\")")
