cmake_minimum_required(VERSION 3.24)
project(FlowAnything VERSION 0.2.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Module archives go into the plugins (shared libraries) too.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
# Link only the libraries a binary uses: every one costs start-up time (docs/architecture.md).
add_link_options(LINKER:--as-needed)
# Executables and plugins side by side: the program finds its plugins next to itself.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

# The instruction set the hot loops are compiled for (docs/performance.md): "auto" picks x86-64-v3
# (AVX2, FMA, BMI2, F16C, MOVBE; x86 CPUs since about 2015) when the building CPU has all of it and
# CMAKE_CXX_FLAGS name no -march of their own, else the compiler's default; any other value is
# passed to -march (x86-64 for binaries that must run on every x86-64 CPU, native for this CPU
# alone). On x86-64 -ffp-contract=off keeps multiply-adds unfused, so every choice gives the bits of
# the baseline build (whose instruction set has no FMA).
set(FLOWANYTHING_ARCH "auto" CACHE STRING "-march for the build: auto, x86-64, x86-64-v3, native, ... (empty: the compiler's default)")
set(_fa_arch "")
set(_fa_x86 OFF)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$" AND NOT CMAKE_OSX_ARCHITECTURES)
  set(_fa_x86 ON)
  add_compile_options(-ffp-contract=off)
endif()
# No code here reads errno after a math call or the floating-point exception flags, so neither
# needs keeping: sqrt becomes one instruction and loops with selects and divisions vectorise.
# Neither option changes a computed value (unlike -ffast-math, which would).
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  add_compile_options(-fno-math-errno -fno-trapping-math)
endif()
if(FLOWANYTHING_ARCH STREQUAL "auto")
  if(_fa_x86 AND NOT CMAKE_CROSSCOMPILING AND NOT CMAKE_CXX_FLAGS MATCHES "-march=")
    include(CheckCXXSourceRuns)
    set(CMAKE_REQUIRED_FLAGS "-march=x86-64-v3")
    # The ISA level as one name (GCC 12, Clang 16): every feature of it, not only the vector ones.
    check_cxx_source_runs("int main() { __builtin_cpu_init(); return __builtin_cpu_supports(\"x86-64-v3\") ? 0 : 1; }" FLOWANYTHING_HOST_HAS_X86_64_V3)
    unset(CMAKE_REQUIRED_FLAGS)
    if(FLOWANYTHING_HOST_HAS_X86_64_V3)
      set(_fa_arch "x86-64-v3")
    endif()
  endif()
else()
  set(_fa_arch "${FLOWANYTHING_ARCH}")
endif()
if(_fa_arch)
  add_compile_options(-march=${_fa_arch})
endif()
message(STATUS "FlowAnything: -march=${_fa_arch} (FLOWANYTHING_ARCH=${FLOWANYTHING_ARCH})")

option(FLOWANYTHING_BUILD_TESTS "Build the GoogleTest suite" ON)
option(FLOWANYTHING_BUILD_BENCHMARKS "Build the Google Benchmark binary" ON)
# The sanitizer suite (docs/hardening.md): everything, tests and fa_fuzz included, with ASan + UBSan.
option(FLOWANYTHING_SANITIZE "Build with -fsanitize=address,undefined" OFF)
if(FLOWANYTHING_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs photo dnn calib3d xphoto ximgproc video videoio optflow)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SPNG REQUIRED IMPORTED_TARGET spng)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
# libdeflate: PNG decoding and checksums (io/deflate.cc has its own encoder); zlib: its tests' decoder.
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
find_package(ZLIB REQUIRED)

# LibTorch (Debian: libtorch-dev) builds the plugin libflowanything_torch.so (TorchScript models, the
# flow networks, training). Without it everything else builds and the torch tests are not built.
find_package(Torch QUIET)
option(FLOWANYTHING_WITH_TORCH "Build the LibTorch plugin" ${Torch_FOUND})
if(FLOWANYTHING_WITH_TORCH AND NOT Torch_FOUND)
  message(FATAL_ERROR "FLOWANYTHING_WITH_TORCH=ON but LibTorch was not found (apt-get install libtorch-dev)")
endif()
message(STATUS "FlowAnything: LibTorch plugin ${FLOWANYTHING_WITH_TORCH}")

# Spring .flo5 flow files are HDF5 (libhdf5-dev); without it the .flo5 reader says so.
find_package(HDF5 COMPONENTS C)

include(cmake/FlowAnythingModules.cmake)

# ---- Modules, in layer order: each links only what it declares (see docs/architecture.md). ----
fa_module(util PUBLIC Threads::Threads opencv_core PRIVATE ${CMAKE_DL_LIBS})
target_compile_definitions(fa_util PRIVATE FLOWANYTHING_PLUGIN_DIR="${CMAKE_BINARY_DIR}")
fa_module(geometry PUBLIC fa_util)
fa_module(io PUBLIC fa_util opencv_imgproc PRIVATE PkgConfig::SPNG PkgConfig::TURBOJPEG PkgConfig::DEFLATE)
fa_module(depth PUBLIC fa_io)
fa_module(mpi PUBLIC fa_util opencv_imgproc)
fa_module(render PUBLIC fa_mpi fa_geometry PRIVATE opencv_photo)
fa_module(scene PUBLIC fa_geometry fa_io PRIVATE opencv_calib3d)
fa_module(inpaint PUBLIC fa_util opencv_imgproc PRIVATE opencv_photo opencv_xphoto)
fa_module(models PUBLIC fa_depth fa_inpaint fa_mpi PRIVATE opencv_dnn)
fa_module(eval PUBLIC fa_io)
fa_module(viz PUBLIC fa_eval)
fa_module(dataset PUBLIC fa_geometry fa_io nlohmann_json::nlohmann_json PRIVATE fa_viz)
# Where a flow dataset's samples live (chairs, things, sintel, kitti, hd1k, spring, middlebury,
# generated in every layout), for training, validation and evaluation alike.
fa_module(datasets PUBLIC fa_io fa_dataset)
fa_module(generator PUBLIC fa_dataset fa_depth fa_render fa_scene fa_inpaint fa_models)
fa_module(controllers PUBLIC fa_generator fa_dataset fa_eval)
fa_module(estimation PUBLIC fa_io fa_models PRIVATE opencv_video)
fa_header_deps(estimation fa_nets)  # flow_network.h: the networks' torch-free options
fa_module(report PUBLIC fa_dataset PRIVATE fa_eval fa_viz fa_train)
# Training, torch-free half: options, data specs, dataset readers, augmentation, the batch loader.
fa_module(train PUBLIC fa_io fa_dataset fa_datasets nlohmann_json::nlohmann_json)
fa_module(cli PUBLIC fa_controllers fa_report fa_eval fa_viz fa_estimation fa_train fa_datasets PRIVATE CLI11::CLI11)
target_compile_definitions(fa_cli PRIVATE FLOWANYTHING_VERSION="${PROJECT_VERSION}")

# OpenCV's imgcodecs (GDAL and ~140 libraries) only in a plugin for formats other than PNG/JPEG.
add_library(flowanything_cvcodecs MODULE src/flowanything/codecs/cv_codecs_plugin.cc)
target_include_directories(flowanything_cvcodecs PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(flowanything_cvcodecs PRIVATE opencv_imgcodecs opencv_videoio opencv_optflow opencv_ximgproc)
target_link_libraries(flowanything_cvcodecs PRIVATE fa_warnings)
set_target_properties(flowanything_cvcodecs PROPERTIES CXX_VISIBILITY_PRESET hidden PREFIX "lib")
# Its doors (header-only tables): io/image_codec.h, estimation/cv_flow.h, scene/graph_segmentation.h.
fa_plugin_folder(codecs fa_io fa_estimation fa_scene)

# HDF5 (.flo5; it links curl, Kerberos, GnuTLS...) likewise.
if(HDF5_FOUND)
  add_library(flowanything_hdf5 MODULE src/flowanything/codecs/hdf5_plugin.cc)
  target_include_directories(flowanything_hdf5 PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${HDF5_INCLUDE_DIRS})
  target_link_libraries(flowanything_hdf5 PRIVATE ${HDF5_C_LIBRARIES} opencv_core)
  target_link_libraries(flowanything_hdf5 PRIVATE fa_warnings)
  set_target_properties(flowanything_hdf5 PROPERTIES CXX_VISIBILITY_PRESET hidden PREFIX "lib")
endif()

if(FLOWANYTHING_WITH_TORCH)
  # The networks (RAFT, SEA-RAFT) and their checkpoints: fa_nets, LibTorch only (src/flowanything/nets).
  add_subdirectory(src/flowanything/nets)
  if(TEST fa_nets_test)
    set_tests_properties(fa_nets_test PROPERTIES LABELS torch TIMEOUT 1800 ENVIRONMENT OMP_WAIT_POLICY=PASSIVE)
  endif()
  # The one place LibTorch is linked into the program: a plugin opened on first use
  # (models/torch_plugin.h) with the TorchScript engine and the networks.
  file(GLOB torch_plugin_sources CONFIGURE_DEPENDS src/flowanything/torch/*.cc)
  list(FILTER torch_plugin_sources EXCLUDE REGEX "_test[.]cc$")
  add_library(flowanything_torch MODULE ${torch_plugin_sources})
  target_include_directories(flowanything_torch PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  # Training (torch/trainer.cc): the torch-free data side, validation on benchmark folders, and
  # c10d's data-parallel groups (torch/distributed.cc): ProcessGroupGloo on the CPU (in libtorch;
  # Debian's headers need libgloo-dev's) and, with a CUDA LibTorch, ProcessGroupNCCL.
  find_path(GLOO_INCLUDE_DIR gloo/algorithm.h HINTS ${TORCH_INCLUDE_DIRS})
  string(FIND "${TORCH_LIBRARIES}" "torch_cuda" fa_torch_cuda_at)
  if(TORCH_CUDA_LIBRARIES OR NOT fa_torch_cuda_at EQUAL -1)
    # ProcessGroupNCCL.hpp includes nccl.h, which LibTorch does not ship: libnccl-dev, the CUDA
    # toolkit's folders, $NCCL_HOME, or the nvidia-nccl wheel beside torch (NCCL_INCLUDE_DIR wins).
    execute_process(COMMAND python3 -c "import nvidia.nccl, os; print(os.path.join(list(nvidia.nccl.__path__)[0], 'include'))"
                    OUTPUT_VARIABLE fa_pip_nccl_include OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    find_path(NCCL_INCLUDE_DIR nccl.h HINTS ${TORCH_INCLUDE_DIRS} $ENV{NCCL_HOME}/include ${fa_pip_nccl_include}
              ${CUDAToolkit_INCLUDE_DIRS} /usr/local/cuda/include)
    if(NCCL_INCLUDE_DIR)
      target_include_directories(flowanything_torch PRIVATE ${NCCL_INCLUDE_DIR})
      target_compile_definitions(flowanything_torch PRIVATE FA_WITH_NCCL USE_C10D_NCCL)
      message(STATUS "LibTorch has CUDA: data-parallel CUDA runs use ProcessGroupNCCL (nccl.h in ${NCCL_INCLUDE_DIR})")
    else()
      message(WARNING "LibTorch has CUDA but nccl.h was not found (set NCCL_INCLUDE_DIR): one GPU per run, no "
                      "data-parallel CUDA runs in this build")
    endif()
    if(NOT GLOO_INCLUDE_DIR)
      message(WARNING "gloo headers not found: data-parallel training on the CPU is off in this build")
    endif()
  elseif(NOT GLOO_INCLUDE_DIR)
    message(FATAL_ERROR "gloo headers not found: apt-get install libgloo-dev (data-parallel training)")
  endif()
  if(GLOO_INCLUDE_DIR)
    find_library(GLOO_LIBRARY gloo)
    target_include_directories(flowanything_torch PRIVATE ${GLOO_INCLUDE_DIR})
    target_compile_definitions(flowanything_torch PRIVATE USE_C10D_GLOO FA_WITH_GLOO)
  endif()
  target_link_libraries(flowanything_torch PRIVATE fa_nets fa_train fa_datasets fa_estimation fa_eval ${TORCH_LIBRARIES} ${CMAKE_DL_LIBS}
                        opencv_core opencv_imgproc)
  if(GLOO_LIBRARY)
    target_link_libraries(flowanything_torch PRIVATE ${GLOO_LIBRARY})
  endif()
  target_link_libraries(flowanything_torch PRIVATE fa_warnings)
  fa_plugin_folder(torch fa_nets fa_train fa_datasets fa_estimation fa_eval)
  set_target_properties(flowanything_torch PROPERTIES CXX_VISIBILITY_PRESET hidden PREFIX "lib")
endif()

add_executable(flowanything cmd/flowanything.cc)
target_link_libraries(flowanything PRIVATE fa_cli)
target_link_libraries(flowanything PRIVATE fa_warnings)
# The plugins are built with the program (it finds them next to itself).
add_dependencies(flowanything flowanything_cvcodecs)
foreach(plugin flowanything_hdf5 flowanything_torch)
  if(TARGET ${plugin})
    add_dependencies(flowanything ${plugin})
  endif()
endforeach()

if(FLOWANYTHING_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_library(fa_testing STATIC src/flowanything/testing/test_data.cc)
  target_link_libraries(fa_testing PUBLIC fa_util opencv_imgcodecs GTest::gtest PRIVATE fa_warnings)
  target_compile_definitions(fa_testing PRIVATE FA_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
                                                FA_CLI_PATH="$<TARGET_FILE:flowanything>")
  # One test process per module (fast: no per-test start-up); cli end-to-end tests are labelled.
  fa_module_test(util)
  fa_module_test(geometry)
  fa_module_test(io DEPS ZLIB::ZLIB)
  if(HDF5_FOUND)
    target_compile_definitions(fa_io_test PRIVATE FA_BUILT_WITH_HDF5=1)
  endif()
  fa_module_test(depth)
  fa_module_test(scene DEPS fa_generator fa_controllers SPLIT "ObjectProposals.*:FillBudget.*" slow)
  fa_module_test(inpaint)
  # Real-data measurements (seconds each) and CLI end-to-end runs are labelled slow / cli; the
  # fast label is the edit-compile-test loop (ctest -L fast).
  fa_module_test(render DEPS fa_generator fa_eval fa_controllers
                 SPLIT "Cracks.ThinHoles*:Agreement.Motorcycle*:Realism.*" slow)
  fa_module_test(generator DEPS fa_eval SPLIT "*ThroughTheCli" cli)
  fa_module_test(eval)
  fa_module_test(dataset)
  fa_module_test(datasets)
  fa_module_test(report)
  fa_module_test(viz)
  fa_module_test(models EXCLUDE torchscript_engine_test.cc SPLIT "ModelCli.*" cli)
  fa_module_test(controllers SPLIT "Runner.*:InpaintPass.*" slow)
  fa_module_test(cli LABELS cli DEPS fa_viz opencv_videoio)
  fa_module_test(train)
  if(FLOWANYTHING_WITH_TORCH)
    # Tests that need LibTorch run in their own process (LibTorch takes ~1 s to load).
    fa_test_binary(fa_torch_test LABELS torch SOURCES src/flowanything/models/torchscript_engine_test.cc
                   DEPS fa_generator)
    # `flowanything train` end to end: overfitting, kill and resume, two processes over Gloo.
    fa_test_binary(fa_trainer_test LABELS torch slow SOURCES src/flowanything/torch/trainer_test.cc DEPS fa_dataset)
  endif()
  fa_layer_checks()
  # Start-up: the program itself must not load LibTorch, GDAL (OpenCV imgcodecs) or HDF5.
  add_test(NAME startup_dependencies
           COMMAND ${CMAKE_COMMAND} -DBINARY=$<TARGET_FILE:flowanything> -P ${PROJECT_SOURCE_DIR}/cmake/CheckStartupDependencies.cmake)
  set_tests_properties(startup_dependencies PROPERTIES LABELS fast)
endif()

# In-process fuzz loop over the readers of untrusted bytes (docs/hardening.md); its test runs a
# bounded time. The .pth readers (nets/zip.cc, nets/pickle.cc) need zlib only, not LibTorch: they
# are compiled in here so that the sanitizer build (FLOWANYTHING_WITH_TORCH=OFF) fuzzes them too.
if(FLOWANYTHING_BUILD_TESTS)
  find_package(ZLIB REQUIRED)
  add_executable(fa_fuzz src/flowanything/testing/fuzz/fuzz_readers.cc
                         src/flowanything/nets/zip.cc src/flowanything/nets/pickle.cc)
  target_include_directories(fa_fuzz PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(fa_fuzz PRIVATE fa_dataset fa_io fa_train ZLIB::ZLIB)
  target_link_libraries(fa_fuzz PRIVATE fa_warnings)
  add_test(NAME fuzz_readers COMMAND fa_fuzz --seconds 12)
  set_tests_properties(fuzz_readers PROPERTIES LABELS "fast;fuzz" TIMEOUT 120)
endif()

if(FLOWANYTHING_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(flowanything_bench bench/generate_bench.cc)
  target_link_libraries(flowanything_bench PRIVATE fa_generator fa_train benchmark::benchmark fa_warnings)
endif()
