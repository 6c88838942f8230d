cmake_minimum_required(VERSION 3.20)
project(Razor VERSION 0.1.0 LANGUAGES CXX)

# Razor: a dynamic multiresolution distribution ray tracer (see README.md).
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# SIMD level. The default (x86-64-v3: AVX2 + FMA) runs on every AVX2 CPU; `native` tunes for
# the build machine (AVX-512 here) and will not run on CPUs without it.
set(RAZOR_ISA "x86-64-v3" CACHE STRING "-march value: x86-64-v3 (portable AVX2), native, x86-64-v4")
option(RAZOR_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# -ffp-contract=off: shared edge vertices of neighbouring grids must round identically wherever
# they are computed, so the compiler may not fuse multiply-adds differently per call site.
add_compile_options(-march=${RAZOR_ISA} -ffp-contract=off -Wall -Wextra -Wno-unused-parameter)
if(RAZOR_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

include(cmake/Dependencies.cmake)
include(cmake/Variants.cmake)

# The renderer's sources: every .cpp under razor/ that is neither a test nor the app. Those
# that include razor/core/config.h read the variant's switches and are compiled once per variant
# (RAZOR_VARIANT_SOURCES); the rest once, into razor_common. The rule that makes this exact:
# only .cpp files include config.h (checked here), so no header carries a switch.
file(GLOB_RECURSE RAZOR_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/razor/*.cpp)
list(FILTER RAZOR_SOURCES EXCLUDE REGEX "_test\\.cpp$|/app/|/testing/")
# The tests' oracles (razor/testing/): compiled into razor_tests only, never into a renderer.
file(GLOB RAZOR_TESTING_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/razor/testing/*.cpp)
list(FILTER RAZOR_TESTING_SOURCES EXCLUDE REGEX "_test\\.cpp$")
file(GLOB_RECURSE RAZOR_HEADERS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/razor/*.h)
foreach(header ${RAZOR_HEADERS})
  file(STRINGS ${header} includes_config REGEX "#include \"razor/core/config.h\"")
  if(includes_config)
    message(FATAL_ERROR "${header} includes razor/core/config.h: only .cpp files may read the variant switches")
  endif()
endforeach()
set(RAZOR_VARIANT_SOURCES "")
set(RAZOR_COMMON_SOURCES "")
set(RAZOR_EMBREE_SOURCES "")
foreach(source ${RAZOR_SOURCES})
  file(STRINGS ${source} includes_config REGEX "#include \"razor/core/config.h\"")
  if(includes_config)
    list(APPEND RAZOR_VARIANT_SOURCES ${source})
  elseif(source MATCHES "/razor/embree/")
    # The Embree twin (razor/embree/): its own target, the only one that compiles against Embree.
    list(APPEND RAZOR_EMBREE_SOURCES ${source})
  else()
    list(APPEND RAZOR_COMMON_SOURCES ${source})
  endif()
endforeach()
file(GLOB_RECURSE RAZOR_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/razor/*_test.cpp)

# One library and one binary per variant (variants/*.cmake): an ablation changes one switch.
file(GLOB RAZOR_VARIANT_FILES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/variants/*.cmake)
foreach(variant_file ${RAZOR_VARIANT_FILES})
  include(${variant_file})
endforeach()

enable_testing()
include(GoogleTest)
add_executable(razor_tests ${RAZOR_TEST_SOURCES} ${RAZOR_TESTING_SOURCES})
target_link_libraries(razor_tests PRIVATE razor_lib_full GTest::gtest_main)
target_compile_definitions(razor_tests PRIVATE RAZOR_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(razor_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
# The command line itself, run as a user would (exit codes and messages).
add_test(NAME cli_tests COMMAND ${CMAKE_SOURCE_DIR}/tests/cli_tests.sh $<TARGET_FILE:razor>)

# libFuzzer targets of the parsers (fuzz/; clang only): `make fuzz`.
option(RAZOR_FUZZ "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)
if(RAZOR_FUZZ)
  add_subdirectory(fuzz)
endif()

file(GLOB RAZOR_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/*.cpp)
add_executable(razor_bench ${RAZOR_BENCH_SOURCES})
target_link_libraries(razor_bench PRIVATE razor_lib_full benchmark::benchmark)
