# razor_add_variant(NAME <name> [SWITCHES <SWITCH>=<0|1> ...])
#
# Builds the renderer library `razor_lib_<name>` and its binary with the given compile-time
# switches (razor/core/config.h lists them and their defaults). The `full` variant's binary is
# `razor`; every other variant's is `razor-<name>`.
function(razor_add_variant)
  cmake_parse_arguments(V "" "NAME" "SWITCHES" ${ARGN})
  set(lib razor_lib_${V_NAME})
  add_library(${lib} STATIC ${RAZOR_SOURCES})
  target_include_directories(${lib} PUBLIC ${CMAKE_SOURCE_DIR} ${CLI11_INCLUDE_DIR})
  set(defs RAZOR_VARIANT_NAME="${V_NAME}" RAZOR_VERSION="${PROJECT_VERSION}")
  foreach(sw ${V_SWITCHES})
    list(APPEND defs RAZOR_${sw})
  endforeach()
  target_compile_definitions(${lib} PUBLIC ${defs})
  target_link_libraries(${lib} PUBLIC embree TBB::tbb OpenImageIO::OpenImageIO
    OpenSubdiv::osdCPU nlohmann_json::nlohmann_json fmt::fmt tinyobjloader::tinyobjloader)
  if(V_NAME STREQUAL "full")
    set(exe razor)
  else()
    set(exe razor-${V_NAME})
  endif()
  file(GLOB app_sources CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/razor/app/*.cpp)
  add_executable(${exe} ${app_sources})
  target_link_libraries(${exe} PRIVATE ${lib})
endfunction()
