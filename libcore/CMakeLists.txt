# libcore: one shared library made of module archives. Each module is a static, position-independent
# library so that a module's tests build without the modules above it, and libcore.so (what the tools
# link) carries every module whole.
#
# gh_module(NAME [TORCH] DEPS ...): sources are libcore/NAME/*.cpp, headers libcore/NAME/*.h,
# included as "NAME/header.h".
set(GH_MODULES "")
function(gh_module name)
  cmake_parse_arguments(M "TORCH" "" "DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cpp)
  if(NOT srcs)
    # A module with no sources yet: an interface target, so dependants still configure.
    add_library(core_${name} INTERFACE)
    target_include_directories(core_${name} INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}
                                                      ${CMAKE_CURRENT_BINARY_DIR}/generated)
    target_link_libraries(core_${name} INTERFACE ${M_DEPS})
    if(M_TORCH)
      target_link_libraries(core_${name} INTERFACE ${TORCH_LIBRARIES})
    endif()
    return()
  endif()
  add_library(core_${name} STATIC ${srcs})
  target_include_directories(core_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
                                                 ${CMAKE_CURRENT_BINARY_DIR}/generated)
  target_link_libraries(core_${name} PUBLIC ${M_DEPS})
  if(M_TORCH)
    target_link_libraries(core_${name} PUBLIC ${TORCH_LIBRARIES})
    # Torch headers are the slowest part of the build: one precompiled header per torch module.
    target_precompile_headers(core_${name} PRIVATE <torch/torch.h>)
  endif()
  set(GH_MODULES ${GH_MODULES} core_${name} PARENT_SCOPE)
endfunction()

configure_file(base/version.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/base/version.h @ONLY)

gh_module(base DEPS Eigen3::Eigen nlohmann_json::nlohmann_json gh_oiio
          OpenMeshCore OpenMP::OpenMP_CXX)
gh_module(templates DEPS core_base CGAL::CGAL)
gh_module(teacher DEPS core_base core_templates)
gh_module(splat TORCH DEPS core_base)
gh_module(geom TORCH DEPS core_base core_templates)
gh_module(model TORCH DEPS core_base core_templates core_splat core_geom core_teacher)

add_library(core SHARED ${CMAKE_CURRENT_SOURCE_DIR}/base/libcore_anchor.cpp)
target_link_libraries(core PUBLIC "$<LINK_LIBRARY:WHOLE_ARCHIVE,${GH_MODULES}>")
set_target_properties(core PROPERTIES OUTPUT_NAME 3dghcore)
