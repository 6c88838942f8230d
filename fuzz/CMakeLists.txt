# libFuzzer targets for the two parsers a user feeds (issue 7): the scene file and OBJ cages.
# Built only with clang and -DRAZOR_FUZZ=ON (the Makefile's `fuzz` target configures
# build-fuzz that way). The parsers' own sources, and tinyobjloader from its header, are
# compiled into each target with coverage instrumentation, AddressSanitizer and UBSan.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "RAZOR_FUZZ=ON needs clang for libFuzzer: configure with -DCMAKE_CXX_COMPILER=clang++ "
                      "(Debian: apt-get install clang)")
endif()

set(fuzz_flags -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
add_library(razor_fuzz_parsers STATIC
  ${CMAKE_SOURCE_DIR}/razor/scene/scene_file.cpp
  ${CMAKE_SOURCE_DIR}/razor/scene/obj_reader.cpp
  ${CMAKE_SOURCE_DIR}/razor/scene/scene.cpp
  ${CMAKE_SOURCE_DIR}/razor/core/vecmath.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/tinyobjloader.cpp)
target_include_directories(razor_fuzz_parsers PUBLIC ${CMAKE_SOURCE_DIR})
target_compile_options(razor_fuzz_parsers PUBLIC ${fuzz_flags})
target_link_libraries(razor_fuzz_parsers PUBLIC nlohmann_json::nlohmann_json fmt::fmt)

foreach(target obj_reader scene_file)
  add_executable(fuzz_${target} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE razor_fuzz_parsers)
  target_compile_definitions(fuzz_${target} PRIVATE RAZOR_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
add_custom_target(fuzz_targets DEPENDS fuzz_obj_reader fuzz_scene_file)
