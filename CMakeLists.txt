cmake_minimum_required(VERSION 3.25)
project(tdh_vision VERSION 0.1.0 LANGUAGES C CXX)

# TDH Vision: stereo vision box for the top deck handler. See README.md.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(TDH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TDH_BUILD_TESTS "Build the GoogleTest suites and integration tests" ON)
option(TDH_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(TDH_FUZZ "Build the libFuzzer targets (clang; scripts/fuzz.sh) instead of their corpus replays" OFF)
option(TDH_TSAN "Build with ThreadSanitizer (scripts/test.sh --tsan)" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d)
find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
# GigE Vision cameras (drivers/camera gige_source) and the simulator's cameras
# (sim_plc/feed) on Aravis; its .pc file needs libusb-1.0's as well.
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)

# Warnings are errors on our own code; third-party headers come in as SYSTEM.
add_library(tdh_warnings INTERFACE)
target_compile_options(tdh_warnings INTERFACE -Wall -Wextra -Werror)

if(TDH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  # gcc 12's flow analysis under these sanitizers warns of uninitialised
  # members inside libstdc++'s own <regex> (std::function moved in its NFA),
  # pulled in by cpp-httplib: not our code, and the release build keeps the
  # warning for ours.
  add_compile_options(-Wno-maybe-uninitialized)
  add_link_options(-fsanitize=address,undefined)
endif()
if(TDH_FUZZ)
  # Every library is instrumented for coverage and the sanitizers; the fuzz
  # targets add libFuzzer's main (fuzz/CMakeLists.txt).
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TDH_FUZZ needs clang (scripts/fuzz.sh sets CC=clang-19 CXX=clang++-19)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(TDH_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # gcc warns that TSan does not model atomic_thread_fence (the block
    # mirror's seqlock); every word there is a std::atomic, so TSan still
    # checks each access, and the warning is not a finding.
    add_compile_options(-Wno-tsan)
  endif()
endif()

# Every component library links tdh_warnings and puts its public headers under
# <component>/include/tdh/<component>/.
function(tdh_library name)
  cmake_parse_arguments(ARG "" "DIR" "SOURCES;DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${ARG_DIR}/include)
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} PRIVATE tdh_warnings)
endfunction()

# Adds each subdirectory of the list that exists and has a CMakeLists.txt, so
# that components can land one at a time.
function(tdh_add_existing_subdirs)
  foreach(dir IN LISTS ARGN)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
      add_subdirectory(${dir})
    endif()
  endforeach()
endfunction()

set(TDH_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR})

tdh_add_existing_subdirs(config vision plc_interface drivers sim_plc app packaging)

if(TDH_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
  enable_testing()
  # The end-to-end tests that hold RESOURCE_LOCK realtime_cpu run one after
  # another: on the 2-core CI machine they are the critical path (about 600
  # of the release run's 830 test-seconds). A fresh clone has no ctest timing
  # history, so without a cost ctest starts them in declaration order, after
  # hundreds of unit tests, and the chain ends late. With this cost they
  # start first and the unit tests fill the other core.
  set(TDH_REALTIME_TEST_COST 1000)
  add_subdirectory(tests)
endif()
# After enable_testing(): the corpus replays are ctest tests.
tdh_add_existing_subdirs(fuzz)
if(TDH_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
