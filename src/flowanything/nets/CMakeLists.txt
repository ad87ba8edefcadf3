# fa_nets: native LibTorch RAFT / RAFT-small / SEA-RAFT (S, M, L) and our own checkpoint reader and
# writer (torch .pth zip+pickle, .safetensors). Depends on LibTorch, zlib and the header-only
# nlohmann-json only: no OpenCV and nothing else from FlowAnything, so the folder can be dropped
# into another layout. Included from the top-level CMakeLists.txt when FLOWANYTHING_WITH_TORCH, or
# built as a project of its own (cmake -S src/flowanything/nets; tools/device/cuda_check.sh does,
# against the LibTorch of a PyTorch wheel: -DCMAKE_PREFIX_PATH=$(python3 -c 'import torch;
# print(torch.utils.cmake_prefix_path)')).
#
# On a machine without GoogleTest, nlohmann-json, zlib headers or OpenCV installed (a GPU box with
# only PyTorch), the standalone build takes them from what `cuda_check.sh pack` carried:
#   FA_GTEST_SOURCE_DIR      GoogleTest sources (the folder of /usr/src/googletest), built here
#   FA_NLOHMANN_INCLUDE_DIR  the folder holding nlohmann/json.hpp
#   FA_ZLIB_INCLUDE_DIR      the folder holding zlib.h and zconf.h (linked to the system libz.so.1)
# The tests read their PNG fixtures with OpenCV where it is found and with their own decoder
# (test_support.h) otherwise. FA_NETS_FORCE_FALLBACKS=ON ignores the installed packages, so that
# these paths can be proven on a machine that has them.
if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  cmake_minimum_required(VERSION 3.18)
  project(fa_nets LANGUAGES C CXX)
  set(CMAKE_CXX_STANDARD 20)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  set(CMAKE_CXX_EXTENSIONS OFF)
  if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
  endif()
  # The value-preserving floating-point options of the top-level build (its CMakeLists.txt); no
  # -march: the compiler's default instruction set.
  if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
    add_compile_options(-ffp-contract=off)
  endif()
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    add_compile_options(-fno-math-errno -fno-trapping-math)
  endif()
endif()
# The repository root (src/flowanything/nets/../../..): the include root and the fixtures' base.
get_filename_component(FA_NETS_REPO_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../../.." ABSOLUTE)

option(FA_NETS_FORCE_FALLBACKS "Ignore installed GTest, nlohmann-json, zlib headers and OpenCV; use the FA_*_DIR fallbacks" OFF)
set(FA_GTEST_SOURCE_DIR "" CACHE PATH "GoogleTest sources, used when GTest is not installed")
set(FA_NLOHMANN_INCLUDE_DIR "" CACHE PATH "Folder holding nlohmann/json.hpp, used when nlohmann_json is not installed")
set(FA_ZLIB_INCLUDE_DIR "" CACHE PATH "Folder holding zlib.h and zconf.h, used when the zlib headers are not installed")

if(NOT Torch_FOUND)
  find_package(Torch REQUIRED)
endif()
find_package(Threads REQUIRED)

if(NOT TARGET ZLIB::ZLIB)
  if(NOT FA_NETS_FORCE_FALLBACKS)
    find_package(ZLIB QUIET)
  endif()
  if(NOT TARGET ZLIB::ZLIB)
    # Headers carried, library from the system (the runtime libz.so.1 is everywhere; libz.so, the
    # development link, may be missing). zlib's ABI has been stable since 1.2.
    if(NOT EXISTS "${FA_ZLIB_INCLUDE_DIR}/zlib.h")
      message(FATAL_ERROR "zlib headers not found: install zlib1g-dev or set FA_ZLIB_INCLUDE_DIR")
    endif()
    find_library(FA_ZLIB_LIBRARY NAMES z libz.so.1 REQUIRED)
    add_library(ZLIB::ZLIB UNKNOWN IMPORTED)
    set_target_properties(ZLIB::ZLIB PROPERTIES IMPORTED_LOCATION "${FA_ZLIB_LIBRARY}"
                                                INTERFACE_INCLUDE_DIRECTORIES "${FA_ZLIB_INCLUDE_DIR}")
    message(STATUS "fa_nets: zlib headers from ${FA_ZLIB_INCLUDE_DIR}, library ${FA_ZLIB_LIBRARY}")
  endif()
endif()

if(NOT TARGET nlohmann_json::nlohmann_json)
  if(NOT FA_NETS_FORCE_FALLBACKS)
    find_package(nlohmann_json 3 QUIET)
  endif()
  if(NOT TARGET nlohmann_json::nlohmann_json)
    if(NOT EXISTS "${FA_NLOHMANN_INCLUDE_DIR}/nlohmann/json.hpp")
      message(FATAL_ERROR "nlohmann-json not found: install nlohmann-json3-dev or set FA_NLOHMANN_INCLUDE_DIR")
    endif()
    add_library(fa_nlohmann_json INTERFACE)
    target_include_directories(fa_nlohmann_json SYSTEM INTERFACE "${FA_NLOHMANN_INCLUDE_DIR}")
    add_library(nlohmann_json::nlohmann_json ALIAS fa_nlohmann_json)
    message(STATUS "fa_nets: nlohmann-json from ${FA_NLOHMANN_INCLUDE_DIR}")
  endif()
endif()

file(GLOB FA_NETS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(FILTER FA_NETS_SOURCES EXCLUDE REGEX "_test[.]cc$")
file(GLOB FA_NETS_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)

# FlowAnything's warnings (cmake/FlowAnythingModules.cmake); the same flags when this folder is
# built on its own.
if(NOT TARGET fa_warnings)
  add_library(fa_warnings INTERFACE)
  target_compile_options(fa_warnings INTERFACE -Wall -Wextra -Wshadow)
endif()

# oneDNN (libdnnl-dev) for the Winograd convolutions of inference (layers.h); without it every
# convolution is LibTorch's.
find_path(FA_DNNL_INCLUDE_DIR oneapi/dnnl/dnnl.hpp)
find_library(FA_DNNL_LIBRARY dnnl)

add_library(fa_nets STATIC ${FA_NETS_SOURCES})
if(FA_DNNL_INCLUDE_DIR AND FA_DNNL_LIBRARY)
  target_include_directories(fa_nets SYSTEM PRIVATE ${FA_DNNL_INCLUDE_DIR})
  target_link_libraries(fa_nets PRIVATE ${FA_DNNL_LIBRARY})
  target_compile_definitions(fa_nets PRIVATE FA_NETS_HAVE_DNNL=1)
else()
  message(STATUS "fa_nets: no oneDNN (libdnnl-dev): LibTorch's convolutions only")
endif()
target_include_directories(fa_nets PUBLIC ${FA_NETS_REPO_ROOT}/src)
target_link_libraries(fa_nets PUBLIC ${TORCH_LIBRARIES} Threads::Threads ZLIB::ZLIB
                              PRIVATE nlohmann_json::nlohmann_json fa_warnings)
# ATen's at::parallel_for (the correlation lookups' loops) is a header template: compiled without
# OpenMP it runs the whole range on the calling thread, whatever torch::set_num_threads says. So
# fa_nets is compiled with OpenMP, against LibTorch's own runtime: Debian's LibTorch links the
# system libgomp (OpenMP::OpenMP_CXX); a PyTorch wheel brings its own renamed copy
# (torch/lib/libgomp-*.so.1), which is then linked instead, so that one process never holds two
# OpenMP thread pools.
find_package(OpenMP REQUIRED COMPONENTS CXX)
file(GLOB FA_TORCH_BUNDLED_GOMP "${TORCH_INSTALL_PREFIX}/lib/libgomp-*.so*")
if(FA_TORCH_BUNDLED_GOMP)
  list(GET FA_TORCH_BUNDLED_GOMP 0 FA_NETS_OPENMP_LIBRARIES)
  message(STATUS "fa_nets: OpenMP from LibTorch's ${FA_NETS_OPENMP_LIBRARIES}")
else()
  set(FA_NETS_OPENMP_LIBRARIES ${OpenMP_CXX_LIBRARIES})
endif()
target_compile_options(fa_nets PRIVATE ${OpenMP_CXX_FLAGS})
target_link_libraries(fa_nets PUBLIC ${FA_NETS_OPENMP_LIBRARIES})
# LibTorch's required flags (the C++11 ABI switch of the build it comes from); the torch target
# carries them too, so in most set-ups this repeats them (CMake drops the duplicates).
separate_arguments(FA_TORCH_CXX_FLAGS UNIX_COMMAND "${TORCH_CXX_FLAGS}")
target_compile_options(fa_nets PUBLIC ${FA_TORCH_CXX_FLAGS})

if(FLOWANYTHING_BUILD_TESTS OR NOT DEFINED FLOWANYTHING_BUILD_TESTS)
  enable_testing()
  if(NOT TARGET GTest::gtest)
    if(NOT FA_NETS_FORCE_FALLBACKS)
      find_package(GTest QUIET)
    endif()
    if(NOT TARGET GTest::gtest)
      if(NOT EXISTS "${FA_GTEST_SOURCE_DIR}/CMakeLists.txt")
        message(FATAL_ERROR "GoogleTest not found: install libgtest-dev or set FA_GTEST_SOURCE_DIR")
      endif()
      set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
      set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
      add_subdirectory("${FA_GTEST_SOURCE_DIR}" "${CMAKE_BINARY_DIR}/fa_googletest" EXCLUDE_FROM_ALL)
      if(NOT TARGET GTest::gtest)  # googletest 1.12 defines these aliases itself, older ones do not
        add_library(GTest::gtest ALIAS gtest)
        add_library(GTest::gtest_main ALIAS gtest_main)
      endif()
      message(STATUS "fa_nets: GoogleTest built from ${FA_GTEST_SOURCE_DIR}")
    endif()
  endif()
  # OpenCV only reads the PNG fixtures; without it test_support.h decodes them itself.
  if(NOT OpenCV_FOUND AND NOT FA_NETS_FORCE_FALLBACKS)
    find_package(OpenCV 4 QUIET COMPONENTS core imgcodecs imgproc)
  endif()
  add_executable(fa_nets_test ${FA_NETS_TESTS})
  target_link_libraries(fa_nets_test PRIVATE fa_nets nlohmann_json::nlohmann_json ZLIB::ZLIB
                                             GTest::gtest GTest::gtest_main fa_warnings)
  if(OpenCV_FOUND AND NOT FA_NETS_FORCE_FALLBACKS)
    target_link_libraries(fa_nets_test PRIVATE ${OpenCV_LIBS})
    target_compile_definitions(fa_nets_test PRIVATE FA_NETS_TEST_OPENCV=1)
  else()
    message(STATUS "fa_nets: fa_nets_test reads its PNG fixtures without OpenCV")
  endif()
  # Tests read the reference fixtures from $FA_REFERENCE_DIR, else FA_SOURCE_DIR
  # "/../shared/data/reference" (skip if absent); FA_TEST_DEVICE=cuda runs the reference checks on
  # the GPU (test_support.h).
  target_compile_definitions(fa_nets_test PRIVATE FA_SOURCE_DIR="${FA_NETS_REPO_ROOT}")
  # One process for all tests (the fixtures are decompressed once per process).
  add_test(NAME fa_nets_test COMMAND fa_nets_test)
endif()

# Speed figures (plain main): ms per pair and peak RSS, random weights; checkpoint load time;
# --device cuda; --train-steps N (the loss over N training steps).
add_executable(fa_nets_bench ${CMAKE_CURRENT_SOURCE_DIR}/bench/fa_nets_bench.cc)
target_link_libraries(fa_nets_bench PRIVATE fa_nets fa_warnings)
# --train-steps reads the reference training batch (fixture_io.h; $FA_REFERENCE_DIR or ../shared).
target_compile_definitions(fa_nets_bench PRIVATE FA_SOURCE_DIR="${FA_NETS_REPO_ROOT}")
