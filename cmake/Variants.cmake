# razor_add_variant(NAME <name> [SWITCHES <SWITCH>=<0|1> ...])
#
# Builds the renderer library `razor_lib_<name>` and its binary with the given compile-time
# switches (razor/core/config.h lists them and their defaults). The `full` variant's binary is
# `razor`; every other variant's is `razor-<name>`.
# The switch-free sources, compiled once (an object library) and archived into every variant's
# library beside its own objects, so one archive resolves calls both ways (the common renderer
# calls the variant's makeFrameEngine).
set(RAZOR_DEPENDENCIES TBB::tbb OpenImageIO::OpenImageIO OpenSubdiv::osdCPU
  nlohmann_json::nlohmann_json fmt::fmt tinyobjloader::tinyobjloader)
function(razor_add_common_library)
  add_library(razor_common OBJECT ${RAZOR_COMMON_SOURCES})
  target_include_directories(razor_common PUBLIC ${CMAKE_SOURCE_DIR} ${CLI11_INCLUDE_DIR})
  target_link_libraries(razor_common PUBLIC ${RAZOR_DEPENDENCIES})
  # The Embree twin (razor/embree/): Razor's shading on Embree's visibility, the comparison tracer.
  add_library(razor_embree OBJECT ${RAZOR_EMBREE_SOURCES})
  target_include_directories(razor_embree PUBLIC ${CMAKE_SOURCE_DIR})
  target_link_libraries(razor_embree PUBLIC embree ${RAZOR_DEPENDENCIES})
endfunction()

function(razor_add_variant)
  cmake_parse_arguments(V "" "NAME" "SWITCHES" ${ARGN})
  if(NOT TARGET razor_common)
    razor_add_common_library()
  endif()
  set(lib razor_lib_${V_NAME})
  # The sources that read switches (razor/core/config.h), compiled for this variant.
  add_library(${lib} STATIC ${RAZOR_VARIANT_SOURCES} $<TARGET_OBJECTS:razor_common> $<TARGET_OBJECTS:razor_embree>)
  target_include_directories(${lib} PUBLIC ${CMAKE_SOURCE_DIR} ${CLI11_INCLUDE_DIR})
  set(defs RAZOR_VARIANT_NAME="${V_NAME}" RAZOR_VERSION="${PROJECT_VERSION}")
  foreach(sw ${V_SWITCHES})
    list(APPEND defs RAZOR_${sw})
  endforeach()
  target_compile_definitions(${lib} PRIVATE ${defs})
  target_link_libraries(${lib} PUBLIC embree ${RAZOR_DEPENDENCIES})
  if(V_NAME STREQUAL "full")
    set(exe razor)
  else()
    set(exe razor-${V_NAME})
  endif()
  file(GLOB app_sources CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/razor/app/*.cpp)
  add_executable(${exe} ${app_sources})
  target_link_libraries(${exe} PRIVATE ${lib})
endfunction()
