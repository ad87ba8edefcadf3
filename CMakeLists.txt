cmake_minimum_required(VERSION 3.22)
project(FlowAnything VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(FLOWANYTHING_BUILD_TESTS "Build the GoogleTest suite" ON)
option(FLOWANYTHING_BUILD_BENCHMARKS "Build the Google Benchmark binary" ON)

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs photo dnn)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

# One library holds all the logic; the executable is a thin shell over it.
file(GLOB_RECURSE FA_SOURCES CONFIGURE_DEPENDS src/flowanything/*.cc)
file(GLOB_RECURSE FA_TESTS CONFIGURE_DEPENDS src/flowanything/*_test.cc)
list(REMOVE_ITEM FA_SOURCES ${FA_TESTS})
list(FILTER FA_SOURCES EXCLUDE REGEX "/testing/")
# src/flowanything/nets/ is its own library (fa_nets, LibTorch only), built by its own CMakeLists.
list(FILTER FA_SOURCES EXCLUDE REGEX "/nets/")
list(FILTER FA_TESTS EXCLUDE REGEX "/nets/")

# LibTorch (Debian: libtorch-dev) runs TorchScript models. On by default when found; without it
# everything but the TorchScript engine builds and its tests skip. Only torchscript_engine.cc
# includes torch headers (slow to compile; they define glog-style CHECK/LOG macros).
find_package(Torch QUIET)
option(FLOWANYTHING_WITH_TORCH "Build the TorchScript engine (LibTorch)" ${Torch_FOUND})
if(FLOWANYTHING_WITH_TORCH AND NOT Torch_FOUND)
  message(FATAL_ERROR "FLOWANYTHING_WITH_TORCH=ON but LibTorch was not found (apt-get install libtorch-dev)")
endif()
if(NOT FLOWANYTHING_WITH_TORCH)
  list(FILTER FA_SOURCES EXCLUDE REGEX "/models/torchscript_engine[.]cc$")
endif()
message(STATUS "FlowAnything: TorchScript engine (LibTorch) ${FLOWANYTHING_WITH_TORCH}")

add_library(flowanything_lib STATIC ${FA_SOURCES})
target_include_directories(flowanything_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_options(flowanything_lib PRIVATE -Wall -Wextra)
target_link_libraries(flowanything_lib PUBLIC ${OpenCV_LIBS} CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(flowanything_lib PUBLIC FLOWANYTHING_VERSION="${PROJECT_VERSION}")
if(FLOWANYTHING_WITH_TORCH)
  target_link_libraries(flowanything_lib PRIVATE ${TORCH_LIBRARIES} ${CMAKE_DL_LIBS})
  target_compile_definitions(flowanything_lib PRIVATE FLOWANYTHING_HAVE_TORCH=1)
endif()
# Spring .flo5 flow files are HDF5 (libhdf5-dev); without it the .flo5 reader says so.
enable_language(C)  # FindHDF5 test-compiles a C file
find_package(HDF5 COMPONENTS C)
if(HDF5_FOUND)
  target_include_directories(flowanything_lib PRIVATE ${HDF5_INCLUDE_DIRS})
  target_link_libraries(flowanything_lib PUBLIC ${HDF5_C_LIBRARIES})
  target_compile_definitions(flowanything_lib PRIVATE FA_HAVE_HDF5=1)
endif()

if(FLOWANYTHING_WITH_TORCH)
  add_subdirectory(src/flowanything/nets)
endif()

add_executable(flowanything cmd/flowanything.cc)
target_link_libraries(flowanything PRIVATE flowanything_lib)

if(FLOWANYTHING_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_executable(flowanything_tests ${FA_TESTS} src/flowanything/testing/test_data.cc)
  target_link_libraries(flowanything_tests PRIVATE flowanything_lib GTest::gtest GTest::gtest_main)
  # Tests find the real data in ../shared/data relative to the project root, and the CLI binary here.
  target_compile_definitions(flowanything_tests PRIVATE
    FA_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
    FA_CLI_PATH="$<TARGET_FILE:flowanything>")
  add_dependencies(flowanything_tests flowanything)
  include(GoogleTest)
  gtest_discover_tests(flowanything_tests DISCOVERY_TIMEOUT 60)
endif()

if(FLOWANYTHING_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(flowanything_bench bench/generate_bench.cc)
  target_link_libraries(flowanything_bench PRIVATE flowanything_lib benchmark::benchmark)
endif()
