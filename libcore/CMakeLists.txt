# libcore: one shared library (libcore3dgh.so, what the tools link) made of modules. Each module's
# sources compile once into an object library; a static archive of those objects lets a module's
# tests build without the modules above it, and the shared library takes all the objects.
#
# gh_module(NAME [TORCH] DEPS ...): sources are libcore/NAME/*.cpp, headers libcore/NAME/*.h,
# included as "NAME/header.h".
set(GH_MODULE_OBJECTS "")
set(GH_MODULE_DEPS "")
function(gh_module name)
  cmake_parse_arguments(M "TORCH" "" "DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cpp)
  set(includes ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/generated)
  set(deps ${M_DEPS})
  if(M_TORCH)
    list(APPEND deps ${TORCH_LIBRARIES})
  endif()
  if(NOT srcs)
    # A module with no sources yet: an interface target, so dependants still configure.
    add_library(core_${name} INTERFACE)
    target_include_directories(core_${name} INTERFACE ${includes})
    target_link_libraries(core_${name} INTERFACE ${deps})
    return()
  endif()
  # CUDA kernels of the module (NAME/cuda/*.cu): compiled whenever nvcc exists, linked with GH_CUDA
  # (the static CUDA runtime also gives the glue the toolkit's headers).
  file(GLOB cuda_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}/cuda/*.cu)
  set(link_kernels OFF)
  if(cuda_srcs AND GH_NVCC_FOUND)
    add_library(core_${name}_cuda OBJECT ${cuda_srcs})
    target_include_directories(core_${name}_cuda PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
    # Kernels are plain C++/CUDA (no torch): -Xcompiler passes the project's warnings through.
    target_compile_options(core_${name}_cuda PRIVATE --expt-relaxed-constexpr -lineinfo
                           -Xcompiler=-Wall,-Wextra,-Wno-unused-parameter)
    set_target_properties(core_${name}_cuda PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)
    if(GH_CUDA)
      set(link_kernels ON)
      list(APPEND deps CUDA::cudart_static)
    endif()
  endif()
  add_library(core_${name}_obj OBJECT ${srcs})
  target_include_directories(core_${name}_obj PUBLIC ${includes})
  target_link_libraries(core_${name}_obj PUBLIC ${deps})
  if(M_TORCH)
    target_precompile_headers(core_${name}_obj REUSE_FROM gh_torch_pch)
  endif()
  set(objects $<TARGET_OBJECTS:core_${name}_obj>)
  if(link_kernels)
    list(APPEND objects $<TARGET_OBJECTS:core_${name}_cuda>)
  elseif(TARGET core_${name}_cuda)
    add_dependencies(core_${name}_obj core_${name}_cuda)  # built (checked) in every build
  endif()
  add_library(core_${name} STATIC ${objects})
  target_include_directories(core_${name} PUBLIC ${includes})
  target_link_libraries(core_${name} PUBLIC ${deps})
  set(GH_MODULE_OBJECTS ${GH_MODULE_OBJECTS} ${objects} PARENT_SCOPE)
  set(GH_MODULE_DEPS ${GH_MODULE_DEPS} ${deps} PARENT_SCOPE)
endfunction()

set(GH_EXTERNAL_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json gh_oiio OpenMeshCore
                     OpenMP::OpenMP_CXX)
# Torch headers are the slowest part of the build: one precompiled header shared by every torch
# target (same flags everywhere, so GCC accepts it).
add_library(gh_torch_pch OBJECT ${CMAKE_CURRENT_SOURCE_DIR}/pch/torch_pch.cpp)
target_link_libraries(gh_torch_pch PUBLIC ${GH_EXTERNAL_DEPS} ${TORCH_LIBRARIES})
target_precompile_headers(gh_torch_pch PRIVATE <torch/torch.h>)
target_compile_options(gh_torch_pch PUBLIC -Winvalid-pch)

configure_file(base/version.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/base/version.h @ONLY)

gh_module(base DEPS ${GH_EXTERNAL_DEPS})
# numpy's RandomState is reproduced bit for bit only without fused multiply-adds.
set_source_files_properties(base/rng.cpp TARGET_DIRECTORY core_base_obj PROPERTIES
                            COMPILE_OPTIONS -ffp-contract=off)
# io: the files between stages (formats registry, data sets, captures, run records, viewer page).
gh_module(io DEPS core_base)
# Where this build puts the viewer page (one of the places `--viewer` looks).
set_source_files_properties(io/viewer.cpp TARGET_DIRECTORY core_io_obj PROPERTIES
                            COMPILE_DEFINITIONS GH_VIEWER_BUNDLE_DIR="${GH_VIEWER_DIST}")
gh_module(templates DEPS core_base CGAL::CGAL)
gh_module(teacher DEPS core_base core_templates)
gh_module(splat TORCH DEPS core_base)
gh_module(geom TORCH DEPS core_base core_io core_templates)
# The z-buffer's two passes recompute each depth and compare bits, and the tile binning counts and
# then writes each splat's tiles: no multiply-add contraction there, so both copies round alike.
if(TARGET core_geom_cuda)
  set_source_files_properties(geom/cuda/mesh_raster_fwd.cu TARGET_DIRECTORY core_geom_cuda
                              PROPERTIES COMPILE_OPTIONS -fmad=false)
  set_source_files_properties(splat/cuda/tile_binning.cu TARGET_DIRECTORY core_splat_cuda
                              PROPERTIES COMPILE_OPTIONS -fmad=false)
endif()
gh_module(model TORCH DEPS core_base core_io core_templates core_splat core_geom ZLIB::ZLIB)
if(GH_CUDA AND GH_NCCL)
  set_source_files_properties(model/distributed.cpp TARGET_DIRECTORY core_model_obj PROPERTIES
      COMPILE_DEFINITIONS USE_C10D_NCCL
      INCLUDE_DIRECTORIES "${GH_NCCL_INCLUDE_DIR};${CUDAToolkit_INCLUDE_DIRS}")
endif()
gh_module(eval TORCH DEPS core_base core_io core_model core_teacher)
# stages: per stage its options, Check() and Run(), on top of every module.
gh_module(stages TORCH DEPS core_io core_templates core_teacher core_geom core_model core_eval)

# Without GH_CUDA but with nvcc: the LibTorch glue of the CUDA branches (*_cuda.cpp, and the
# dispatching files, whose CUDA branches are compiled only under GH_WITH_CUDA) is compiled here
# against whichever LibTorch was found, so a glue error shows on CPU-only machines too. Never
# linked: the CUDA stream accessor is a stand-in there (base/cuda_stream.h).
if(GH_NVCC_FOUND AND NOT GH_CUDA)
  # The dispatching files too, so their GH_WITH_CUDA branches are compiled.
  file(GLOB glue_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/*_cuda.cpp)
  list(APPEND glue_srcs ${CMAKE_CURRENT_SOURCE_DIR}/splat/render.cpp
       ${CMAKE_CURRENT_SOURCE_DIR}/geom/mesh_raster.cpp ${PROJECT_SOURCE_DIR}/bench/splat_bench.cpp)
  add_library(gh_cuda_glue_check OBJECT ${glue_srcs})
  target_include_directories(gh_cuda_glue_check PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
                             ${CMAKE_CURRENT_BINARY_DIR}/generated)
  target_link_libraries(gh_cuda_glue_check PRIVATE ${GH_EXTERNAL_DEPS} ${TORCH_LIBRARIES})
  target_compile_definitions(gh_cuda_glue_check PRIVATE GH_WITH_CUDA GH_CUDA_COMPILE_CHECK)
  add_dependencies(core_splat_obj gh_cuda_glue_check)
endif()

# The shared library links the external dependencies only (module archives are inside it).
list(FILTER GH_MODULE_DEPS EXCLUDE REGEX "^core_")
list(REMOVE_DUPLICATES GH_MODULE_DEPS)
add_library(core SHARED ${CMAKE_CURRENT_SOURCE_DIR}/libcore_anchor.cpp ${GH_MODULE_OBJECTS})
target_include_directories(core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
                                       ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(core PUBLIC ${GH_MODULE_DEPS} CGAL::CGAL ${TORCH_LIBRARIES})
set_target_properties(core PROPERTIES OUTPUT_NAME 3dghcore)
