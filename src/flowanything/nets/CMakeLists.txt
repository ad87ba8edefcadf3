# fa_nets: native LibTorch RAFT / RAFT-small / SEA-RAFT (S, M, L) and our own checkpoint reader and
# writer (torch .pth zip+pickle, .safetensors). Depends on LibTorch, zlib and the header-only
# nlohmann-json only: no OpenCV and nothing else from FlowAnything, so the folder can be dropped
# into another layout. Included from the top-level CMakeLists.txt when FLOWANYTHING_WITH_TORCH.

if(NOT Torch_FOUND)
  find_package(Torch REQUIRED)
endif()
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)
if(NOT TARGET nlohmann_json::nlohmann_json)
  find_package(nlohmann_json 3 REQUIRED)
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

add_library(fa_nets STATIC ${FA_NETS_SOURCES})
target_include_directories(fa_nets PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(fa_nets PUBLIC ${TORCH_LIBRARIES} Threads::Threads ZLIB::ZLIB
                              PRIVATE nlohmann_json::nlohmann_json fa_warnings)

if(FLOWANYTHING_BUILD_TESTS OR NOT DEFINED FLOWANYTHING_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  if(NOT OpenCV_FOUND)
    find_package(OpenCV 4 REQUIRED COMPONENTS core imgcodecs imgproc)
  endif()
  add_executable(fa_nets_test ${FA_NETS_TESTS})
  target_link_libraries(fa_nets_test PRIVATE fa_nets nlohmann_json::nlohmann_json ${OpenCV_LIBS}
                                             GTest::gtest GTest::gtest_main fa_warnings)
  # Tests read the reference fixtures from FA_SOURCE_DIR "/../shared/data/reference" (skip if absent).
  target_compile_definitions(fa_nets_test PRIVATE FA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # One process for all tests (the fixtures are decompressed once per process).
  add_test(NAME fa_nets_test COMMAND fa_nets_test)
endif()

# Speed figures (plain main): ms per pair and peak RSS, random weights; checkpoint load time.
add_executable(fa_nets_bench ${CMAKE_CURRENT_SOURCE_DIR}/bench/fa_nets_bench.cc)
target_link_libraries(fa_nets_bench PRIVATE fa_nets fa_warnings)
