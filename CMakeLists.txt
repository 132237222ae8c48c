cmake_minimum_required(VERSION 3.25)
project(hri VERSION 0.1.0 LANGUAGES CXX)

option(HRI_BUILD_TESTS "Build the Catch2 test suite" ON)
option(HRI_BUILD_BENCHMARKS "Build the benchmarks under tests/bench" ON)
option(HRI_BUILD_FUZZERS "Build libFuzzer targets (clang only)" OFF)
option(HRI_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" OFF)
option(HRI_WITH_FREENECT "Build the kinect and fakenect sources with libfreenect" ON)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# ASan+UBSan, as SQLite's sdevtest runs them: cmake -DCMAKE_BUILD_TYPE=Asan
set(CMAKE_CXX_FLAGS_ASAN "-O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined"
    CACHE STRING "Flags for the ASan+UBSan build" FORCE)
set(CMAKE_EXE_LINKER_FLAGS_ASAN "-fsanitize=address,undefined" CACHE STRING "" FORCE)
set(CMAKE_SHARED_LINKER_FLAGS_ASAN "-fsanitize=address,undefined" CACHE STRING "" FORCE)
set(CMAKE_CXX_FLAGS_TSAN "-O1 -g -fsanitize=thread" CACHE STRING "Flags for the TSan build" FORCE)
set(CMAKE_EXE_LINKER_FLAGS_TSAN "-fsanitize=thread" CACHE STRING "" FORCE)

add_compile_options(-Wall -Wextra)
if(HRI_WARNINGS_AS_ERRORS)
  add_compile_options(-Werror)
endif()
# GCC 12 reports false -Wrestrict positives inside libstdc++'s string concatenation at -O2
# (GCC bug 105329); silence it there.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  add_compile_options(-Wno-restrict)
endif()

# Fuzzing build (scripts/fuzz.sh): every library is instrumented for libFuzzer's coverage
# feedback and built with ASan+UBSan; the fuzz targets in tests/fuzz add the libFuzzer main.
if(HRI_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "HRI_BUILD_FUZZERS needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -g)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Threads REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS system)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs objdetect video ml)
# What the program links: imgcodecs only in tests and benchmarks, as a reference decoder
# (perception/CMakeLists.txt says why).
set(HRI_OPENCV_LIBS opencv_core opencv_imgproc opencv_objdetect opencv_video opencv_ml)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ESPEAK_NG REQUIRED IMPORTED_TARGET espeak-ng)
# ALSA: the live microphone and the robot's speaker (perception/sources/alsa_mic, speech/voice).
pkg_check_modules(ALSA REQUIRED IMPORTED_TARGET alsa)
# Debian's pocketsphinx.pc names /usr/include/sphinxbase, which bookworm does not ship (the
# headers are under the multiarch folder): keep only the include folders that exist.
pkg_check_modules(POCKETSPHINX REQUIRED pocketsphinx sphinxbase)
add_library(hri_pocketsphinx INTERFACE)
foreach(dir IN LISTS POCKETSPHINX_INCLUDE_DIRS)
  if(EXISTS "${dir}")
    target_include_directories(hri_pocketsphinx SYSTEM INTERFACE "${dir}")
  endif()
endforeach()
target_link_libraries(hri_pocketsphinx INTERFACE ${POCKETSPHINX_LINK_LIBRARIES})
if(HRI_WITH_FREENECT)
  pkg_check_modules(FREENECT REQUIRED IMPORTED_TARGET libfreenect)
endif()

include(cmake/HriEmbed.cmake)


add_subdirectory(storage)
add_subdirectory(perception)
add_subdirectory(fusion)
add_subdirectory(api)
add_subdirectory(server)

if(HRI_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(HRI_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()
