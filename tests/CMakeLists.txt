# One GoogleTest executable per libcore module: tests/<module>/*_test.cpp -> test_<module>, linked
# against that module's archive (and what it depends on), so a module's tests build on their own.
include(GoogleTest)
# gh_test_executable(NAME [TORCH] SOURCES ... LIBS ... [DEFS ...]): a GoogleTest executable of the
# sources with the shared main and helpers (test_main.cpp, test_util.cpp), linked against LIBS,
# told the source and build folders (GH_SOURCE_DIR, GH_BINARY_DIR, and DEFS); TORCH: with the
# shared torch precompiled header.
function(gh_test_executable name)
  cmake_parse_arguments(E "TORCH" "" "SOURCES;LIBS;DEFS" ${ARGN})
  add_executable(${name} ${E_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/test_main.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/test_util.cpp)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${E_LIBS} GTest::gtest)
  target_compile_definitions(${name} PRIVATE
      GH_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GH_BINARY_DIR="${PROJECT_BINARY_DIR}" ${E_DEFS})
  if(E_TORCH)
    target_precompile_headers(${name} REUSE_FROM gh_torch_pch)
    # The shared PCH is compiled as PIC (library code); GCC refuses it under -fPIE.
    set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE OFF)
    target_compile_options(${name} PRIVATE -fPIC)
  endif()
endfunction()

function(gh_test module)
  cmake_parse_arguments(T "TORCH" "" "DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cpp)
  if(NOT srcs)
    return()
  endif()
  set(torch "")
  if(T_TORCH)
    set(torch TORCH)
  endif()
  gh_test_executable(test_${module} ${torch} SOURCES ${srcs} LIBS core_${module} ${T_DEPS})
  gtest_discover_tests(test_${module} DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 600)
endfunction()

gh_test(base)
gh_test(io)
gh_test(templates)
gh_test(teacher)
gh_test(splat TORCH)
gh_test(geom TORCH)
# The model and eval tests make their tiny data sets with the teacher stage.
gh_test(model TORCH DEPS core_stages)
# train_faults_test.cpp runs the train, render and swap tools (faults, kills at their renames).
add_dependencies(test_model train render swap)
gh_test(eval TORCH DEPS core_stages)
gh_test(stages TORCH)

# Tool-level tests: run the built executables (bad paths, bad options, exit codes, small end to end).
file(GLOB tool_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/*_test.cpp)
if(tool_tests)
  gh_test_executable(test_tools SOURCES ${tool_tests} LIBS core_stages
                     DEFS GH_TOOLS_DIR="${PROJECT_BINARY_DIR}/tools")
  add_dependencies(test_tools ${GH_TOOL_TARGETS})
  gtest_discover_tests(test_tools DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 900)
endif()

# The batch-farm scripts on a real one-node Slurm cluster (tests/farm): skipped, with the reason,
# where the machine cannot run one (exit 77). It uses both cores, so it runs alone.
add_executable(snapshot_diff ${CMAKE_CURRENT_SOURCE_DIR}/farm/snapshot_diff.cpp)
target_link_libraries(snapshot_diff PRIVATE ${TORCH_LIBRARIES})
add_test(NAME farm.SlurmPipeline
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/farm/slurm_pipeline_test.sh ${PROJECT_SOURCE_DIR}
                 ${PROJECT_BINARY_DIR} $<TARGET_FILE:snapshot_diff>)
set_tests_properties(farm.SlurmPipeline PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 RUN_SERIAL TRUE)

# The viewer page in headless Chromium: a tiny trained generator (in process), the built render and
# swap tools with --viewer, viewer/test/drive.mjs to drive the browser. Skips when there is no
# browser or the page could not be built.
file(GLOB viewer_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/viewer/*_test.cpp)
if(viewer_tests)
  if(GH_VIEWER_BUILT)
    set(viewer_built 1)
  else()
    set(viewer_built 0)
  endif()
  gh_test_executable(test_viewer TORCH SOURCES ${viewer_tests} LIBS core_stages
                     DEFS GH_TOOLS_DIR="${PROJECT_BINARY_DIR}/tools" GH_NODE="${GH_NODE}"
                          GH_VIEWER_BUILT=${viewer_built})
  add_dependencies(test_viewer render swap gh_viewer)
  # One CTest test for the whole executable: its tests share one browser run (about a minute), which
  # per-test discovery would repeat for each. Skipped tests (no browser) make CTest report a skip.
  add_test(NAME ViewerTest.InChromium COMMAND test_viewer)
  set_tests_properties(ViewerTest.InChromium PROPERTIES TIMEOUT 600 LABELS browser
                       SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endif()
