# Installs the restir C API under a prefix: the shared and static libraries, restir.h, the
# pkg-config file restir.pc and the CMake package (find_package(restir) -> restir::restir).
#
#   cargo build --release && cmake -DPREFIX=/usr/local -P cmake/install.cmake
#
# Options: -DPREFIX=<dir> (required), -DLIBDIR=<dir below PREFIX> (default lib),
# -DTARGET_DIR=<cargo target directory> (default: target/ beside this folder; the libraries are
# taken from its release/ subfolder).

cmake_minimum_required(VERSION 3.21)

if(NOT DEFINED PREFIX OR PREFIX STREQUAL "")
  message(FATAL_ERROR "set the install prefix: cmake -DPREFIX=/usr/local -P cmake/install.cmake")
endif()
get_filename_component(PREFIX "${PREFIX}" ABSOLUTE)
if(NOT DEFINED LIBDIR)
  set(LIBDIR lib)
endif()
get_filename_component(_root "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)
if(NOT DEFINED TARGET_DIR)
  set(TARGET_DIR "${_root}/target")
endif()
set(_release "${TARGET_DIR}/release")

foreach(_f "${_release}/librestir.so" "${_release}/librestir.a" "${_root}/include/restir.h")
  if(NOT EXISTS "${_f}")
    message(FATAL_ERROR "${_f} is missing: run `cargo build --release` first")
  endif()
endforeach()

# The package version, from Cargo.toml.
file(STRINGS "${_root}/Cargo.toml" _version_line REGEX "^version = \"[0-9]+\\.[0-9]+\\.[0-9]+\"" LIMIT_COUNT 1)
string(REGEX REPLACE "^version = \"([0-9]+)\\.([0-9]+)\\.([0-9]+)\"" "\\1.\\2.\\3" VERSION "${_version_line}")
string(REGEX REPLACE "^([0-9]+)\\..*" "\\1" _major "${VERSION}")
if(NOT VERSION MATCHES "^[0-9]+\\.[0-9]+\\.[0-9]+$")
  message(FATAL_ERROR "cannot read the package version from Cargo.toml")
endif()

# Which Embree the library was linked against (its DT_NEEDED entry).
file(STRINGS "${_release}/librestir.so" _embree REGEX "^libembree[34]\\.so" LIMIT_COUNT 1)
string(REGEX REPLACE "^lib(embree[34])\\.so.*" "\\1" _embree "${_embree}")
if(NOT _embree MATCHES "^embree[34]$")
  message(FATAL_ERROR "cannot tell which Embree ${_release}/librestir.so needs")
endif()
# What a static link of librestir.a needs besides it (rustc --print native-static-libs on
# Linux, with the Embree the build found).
set(STATIC_LIBS "-l${_embree} -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc")
set(STATIC_LIBS_CMAKE "${_embree};gcc_s;util;rt;m;dl")

# The shared library's SONAME, if it has one.
set(SONAME_PROPERTY "IMPORTED_NO_SONAME TRUE")
find_program(_readelf readelf)
if(_readelf)
  execute_process(COMMAND "${_readelf}" -d "${_release}/librestir.so"
    OUTPUT_VARIABLE _dynamic RESULT_VARIABLE _rc)
  if(_rc EQUAL 0 AND _dynamic MATCHES "\\(SONAME\\)[^[]*\\[([^]]+)\\]")
    set(SONAME_PROPERTY "IMPORTED_SONAME \"${CMAKE_MATCH_1}\"")
  endif()
endif()

set(_lib "${PREFIX}/${LIBDIR}")
file(MAKE_DIRECTORY "${_lib}" "${PREFIX}/include" "${_lib}/pkgconfig" "${_lib}/cmake/restir")

# Libraries: librestir.so.X.Y.Z with the links librestir.so.X and librestir.so.
file(COPY_FILE "${_release}/librestir.so" "${_lib}/librestir.so.${VERSION}")
file(CREATE_LINK "librestir.so.${VERSION}" "${_lib}/librestir.so.${_major}" SYMBOLIC)
file(CREATE_LINK "librestir.so.${_major}" "${_lib}/librestir.so" SYMBOLIC)
file(COPY_FILE "${_release}/librestir.a" "${_lib}/librestir.a")
file(COPY_FILE "${_root}/include/restir.h" "${PREFIX}/include/restir.h")

configure_file("${CMAKE_CURRENT_LIST_DIR}/restir.pc.in" "${_lib}/pkgconfig/restir.pc" @ONLY)
configure_file("${CMAKE_CURRENT_LIST_DIR}/restirConfig.cmake.in"
  "${_lib}/cmake/restir/restirConfig.cmake" @ONLY)
include(CMakePackageConfigHelpers)
write_basic_package_version_file("${_lib}/cmake/restir/restirConfigVersion.cmake"
  VERSION "${VERSION}" COMPATIBILITY SameMajorVersion)

message(STATUS "installed restir ${VERSION} (${_embree}) under ${PREFIX}")
