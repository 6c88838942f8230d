# Third-party dependencies, all from Debian 12 packages (see ../shared/notes/dependencies.md).
find_package(embree 3 REQUIRED)          # target `embree` (not namespaced)
find_package(TBB REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(fmt REQUIRED)
find_package(tinyobjloader REQUIRED)

# OpenImageIO's exported target names /usr/include/opencv4, which Debian does not ship unless
# libopencv-dev is installed; CMake then refuses to generate. Drop the missing directory.
find_package(OpenImageIO CONFIG REQUIRED)
get_target_property(_oiio_inc OpenImageIO::OpenImageIO INTERFACE_INCLUDE_DIRECTORIES)
set(_oiio_kept "")
foreach(dir ${_oiio_inc})
  if(EXISTS "${dir}" OR dir MATCHES "^\\$<")
    list(APPEND _oiio_kept "${dir}")
  endif()
endforeach()
set_target_properties(OpenImageIO::OpenImageIO PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_oiio_kept}")

# Debian's OpenSubdivTargets.cmake names static libraries the package does not ship, so
# find_package(OpenSubdiv) fails; make the imported target from the shared library.
find_path(OPENSUBDIV_INCLUDE_DIR opensubdiv/far/topologyRefiner.h REQUIRED)
find_library(OPENSUBDIV_CPU_LIBRARY osdCPU REQUIRED)
add_library(OpenSubdiv::osdCPU SHARED IMPORTED)
set_target_properties(OpenSubdiv::osdCPU PROPERTIES
  IMPORTED_LOCATION "${OPENSUBDIV_CPU_LIBRARY}"
  INTERFACE_INCLUDE_DIRECTORIES "${OPENSUBDIV_INCLUDE_DIR}")

# CLI11 is header only (Debian: libcli11-dev).
find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)
