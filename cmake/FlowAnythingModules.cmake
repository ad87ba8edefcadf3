# One static library per folder of src/flowanything (COLMAP's pattern): fa_module(NAME PUBLIC deps...
# PRIVATE deps...) builds fa_NAME from NAME/*.cc (tests excluded) with the links it declares.
# fa_layer_checks() then links every module into a shared library with -Wl,--no-undefined, so a
# module that calls into one it does not declare fails the build (docs/architecture.md).
set(FA_SRC ${PROJECT_SOURCE_DIR}/src/flowanything)
set_property(GLOBAL PROPERTY FA_MODULES "")

# The one set of warnings for every target built from our sources (pbrt's pbrt_warnings), linked
# PRIVATE so that it never reaches a consumer's flags. -Wshadow: a local that hides a member or an
# outer variable reads like the same thing and is not; LibTorch's and OpenCV's headers come in
# as -isystem and stay quiet.
add_library(fa_warnings INTERFACE)
target_compile_options(fa_warnings INTERFACE -Wall -Wextra -Wshadow)
# CI builds with warnings as errors (.ci/run), so that none creeps in; off by default, so that a
# newer compiler's new warning does not stop someone's build.
option(FLOWANYTHING_WERROR "Treat warnings in FlowAnything's own code as errors" OFF)
if(FLOWANYTHING_WERROR)
  target_compile_options(fa_warnings INTERFACE -Werror)
endif()

function(fa_module name)
  cmake_parse_arguments(ARG "" "" "PUBLIC;PRIVATE" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${FA_SRC}/${name}/*.cc)
  list(FILTER sources EXCLUDE REGEX "_test[.]cc$")
  add_library(fa_${name} STATIC ${sources})
  target_include_directories(fa_${name} PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(fa_${name} PUBLIC ${ARG_PUBLIC} PRIVATE ${ARG_PRIVATE} fa_warnings)
  set_property(GLOBAL APPEND PROPERTY FA_MODULES ${name})
  set_property(GLOBAL PROPERTY FA_DEPS_${name} ${ARG_PUBLIC} ${ARG_PRIVATE})
endfunction()

# Headers a module or plugin folder may include without linking their module: the torch-free
# interface headers of a plugin door or of fa_nets (fa_header_deps(estimation fa_nets)). The
# include check (fa_layer_checks) allows them; the link check is unaffected.
function(fa_header_deps name)
  set_property(GLOBAL APPEND PROPERTY FA_DEPS_${name} ${ARGN})
endfunction()

# A plugin's source folder and the modules it links (or includes the doors of), for the include
# check: fa_plugin_folder(torch fa_nets fa_train ...).
function(fa_plugin_folder folder)
  set_property(GLOBAL APPEND PROPERTY FA_PLUGIN_FOLDERS ${folder})
  set_property(GLOBAL PROPERTY FA_DEPS_${folder} ${ARGN})
endfunction()

# A GoogleTest binary run as one test process, or two: with SPLIT "PATTERN" LABEL, the tests
# matching the gtest filter PATTERN run as TARGET_LABEL with that label and the rest as TARGET.
function(fa_test_binary target)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;LABELS;SPLIT" ${ARGN})
  add_executable(${target} ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} fa_testing GTest::gtest GTest::gtest_main opencv_imgcodecs fa_warnings)
  target_compile_definitions(${target} PRIVATE FA_SOURCE_DIR="${PROJECT_SOURCE_DIR}" FA_CLI_PATH="$<TARGET_FILE:flowanything>")
  add_dependencies(${target} flowanything)
  if(TARGET flowanything_torch)
    add_dependencies(${target} flowanything_torch)
  endif()
  if(NOT ARG_LABELS)
    set(ARG_LABELS fast)
  endif()
  if(ARG_SPLIT)
    list(GET ARG_SPLIT 0 pattern)
    list(GET ARG_SPLIT 1 label)
    add_test(NAME ${target} COMMAND ${target} --gtest_color=no --gtest_filter=-${pattern})
    add_test(NAME ${target}_${label} COMMAND ${target} --gtest_color=no --gtest_filter=${pattern})
    set_tests_properties(${target}_${label} PROPERTIES LABELS "${label}" TIMEOUT 1800)
  else()
    add_test(NAME ${target} COMMAND ${target} --gtest_color=no)
  endif()
  # Tests run two at a time (ctest -j2) on CI's 2 cores: spinning OpenMP threads would make two
  # LibTorch tests slow each other down many times over (util/openmp_wait.h).
  set_tests_properties(${target} PROPERTIES LABELS "${ARG_LABELS}" TIMEOUT 1800 ENVIRONMENT OMP_WAIT_POLICY=PASSIVE)
  if(ARG_SPLIT)
    set_tests_properties(${target}_${label} PROPERTIES ENVIRONMENT OMP_WAIT_POLICY=PASSIVE)
  endif()
endfunction()

# The tests of module NAME (NAME/*_test.cc, less EXCLUDE) in one binary fa_NAME_test.
function(fa_module_test name)
  cmake_parse_arguments(ARG "" "" "DEPS;LABELS;EXCLUDE;SPLIT" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${FA_SRC}/${name}/*_test.cc)
  foreach(ex ${ARG_EXCLUDE})
    list(FILTER sources EXCLUDE REGEX "/${ex}$")
  endforeach()
  fa_test_binary(fa_${name}_test SOURCES ${sources} DEPS fa_${name} ${ARG_DEPS} LABELS ${ARG_LABELS} SPLIT ${ARG_SPLIT})
endfunction()

function(fa_layer_checks)
  get_property(modules GLOBAL PROPERTY FA_MODULES)
  set(empty ${CMAKE_BINARY_DIR}/fa_layercheck_empty.cc)
  file(WRITE ${empty} "// Layer check: the module's archive, linked whole with only its declared dependencies.\n")
  foreach(m ${modules})
    add_library(fa_${m}_layercheck SHARED ${empty})
    target_link_libraries(fa_${m}_layercheck PRIVATE "$<LINK_LIBRARY:WHOLE_ARCHIVE,fa_${m}>")
    target_link_options(fa_${m}_layercheck PRIVATE -Wl,--no-undefined)
    set_target_properties(fa_${m}_layercheck PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/layercheck)
  endforeach()
  # The include check: every file of a module (or plugin folder) includes only headers of itself
  # and of what it declares, transitively, and names no namespace of another module (a forward
  # declaration of train:: types in models/ would hide a wrong-way call through a plugin door).
  get_property(plugin_folders GLOBAL PROPERTY FA_PLUGIN_FOLDERS)
  set(table "set(FA_FOLDERS ${modules} ${plugin_folders})\n")
  foreach(m ${modules} ${plugin_folders})
    set(todo ${m})
    set(seen "")
    while(todo)
      list(POP_FRONT todo cur)
      get_property(deps GLOBAL PROPERTY FA_DEPS_${cur})
      foreach(d ${deps})
        if(d MATCHES "^fa_(.+)$")
          set(dn ${CMAKE_MATCH_1})
          if(NOT dn IN_LIST seen)
            list(APPEND seen ${dn})
            list(APPEND todo ${dn})
          endif()
        endif()
      endforeach()
    endwhile()
    string(APPEND table "set(FA_ALLOWED_${m} ${seen})\n")
  endforeach()
  file(WRITE ${CMAKE_BINARY_DIR}/layercheck/includes.cmake "${table}")
  add_test(NAME layering_includes
           COMMAND ${CMAKE_COMMAND} -DTABLE=${CMAKE_BINARY_DIR}/layercheck/includes.cmake -DSRC=${FA_SRC}
                   -P ${PROJECT_SOURCE_DIR}/cmake/CheckIncludes.cmake)
  # ...and is tested: a models header that forward-declares train's types (the plugin door as it
  # once was) must fail it.
  add_test(NAME layering_door_violation
           COMMAND ${CMAKE_COMMAND} -DTABLE=${CMAKE_BINARY_DIR}/layercheck/includes.cmake -DSRC=${FA_SRC}
                   -DFILE=${FA_SRC}/testing/layering/models_door_violation.h -DAS=models
                   -P ${PROJECT_SOURCE_DIR}/cmake/CheckIncludes.cmake)
  set_tests_properties(layering_includes layering_door_violation PROPERTIES LABELS fast)
  # It must fail for the right reason, not for any error of the script.
  set_tests_properties(layering_door_violation PROPERTIES PASS_REGULAR_EXPRESSION "names[ \n]+namespace[ \n]+train")
  # The check itself is tested: io calling into dataset must fail to link; io calling io must link.
  foreach(kind violation control)
    add_library(fa_layer_${kind} SHARED EXCLUDE_FROM_ALL ${FA_SRC}/testing/layering/io_${kind}.cc)
    target_link_libraries(fa_layer_${kind} PRIVATE fa_io)
    target_link_options(fa_layer_${kind} PRIVATE -Wl,--no-undefined)
    set_target_properties(fa_layer_${kind} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/layercheck)
    add_test(NAME layering_${kind}
             COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target fa_layer_${kind})
    set_tests_properties(layering_${kind} PROPERTIES LABELS fast RUN_SERIAL TRUE)
  endforeach()
  set_tests_properties(layering_violation PROPERTIES WILL_FAIL TRUE)
endfunction()
