# One executable per folder: tools/<stage>/main.cpp -> <stage>. Mains stay thin: parse, check, call
# one Run<Stage>() in libcore, map errors to exit codes (tools/common/tool_main.h).
set(GH_TOOLS make-dataset fit-hair build-pca train render swap)
set(tool_targets "")
foreach(tool ${GH_TOOLS})
  add_executable(${tool} ${CMAKE_CURRENT_SOURCE_DIR}/${tool}/main.cpp)
  target_include_directories(${tool} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/common)
  target_link_libraries(${tool} PRIVATE core CLI11::CLI11)
  list(APPEND tool_targets ${tool})
endforeach()
# render and swap copy the viewer page for --viewer: build it with them.
add_dependencies(render gh_viewer)
add_dependencies(swap gh_viewer)
set(GH_TOOL_TARGETS ${tool_targets} PARENT_SCOPE)
