# One GoogleTest executable per libcore module: tests/<module>/*_test.cpp -> test_<module>, linked
# against that module's archive (and what it depends on), so a module's tests build on their own.
include(GoogleTest)
function(gh_test module)
  cmake_parse_arguments(T "TORCH" "" "" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cpp)
  if(NOT srcs)
    return()
  endif()
  add_executable(test_${module} ${srcs} ${CMAKE_CURRENT_SOURCE_DIR}/test_main.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/test_util.cpp)
  target_include_directories(test_${module} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(test_${module} PRIVATE core_${module} GTest::gtest)
  target_compile_definitions(test_${module} PRIVATE
      GH_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GH_BINARY_DIR="${PROJECT_BINARY_DIR}")
  if(T_TORCH)
    target_precompile_headers(test_${module} REUSE_FROM gh_torch_pch)
    # The shared PCH is compiled as PIC (library code); GCC refuses it under -fPIE.
    set_target_properties(test_${module} PROPERTIES POSITION_INDEPENDENT_CODE OFF)
    target_compile_options(test_${module} PRIVATE -fPIC)
  endif()
  gtest_discover_tests(test_${module} DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 600)
endfunction()

gh_test(base)
gh_test(templates)
gh_test(teacher)
gh_test(splat TORCH)
gh_test(geom TORCH)
gh_test(model TORCH)
gh_test(eval TORCH)
gh_test(app TORCH)

# Tool-level tests: run the built executables (bad paths, bad options, exit codes, small end to end).
file(GLOB tool_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/*_test.cpp)
if(tool_tests)
  add_executable(test_tools ${tool_tests} ${CMAKE_CURRENT_SOURCE_DIR}/test_main.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/test_util.cpp)
  target_include_directories(test_tools PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(test_tools PRIVATE core_base GTest::gtest)
  target_compile_definitions(test_tools PRIVATE
      GH_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GH_BINARY_DIR="${PROJECT_BINARY_DIR}"
      GH_TOOLS_DIR="${PROJECT_BINARY_DIR}/tools")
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
