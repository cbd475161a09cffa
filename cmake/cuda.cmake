# GH_CUDA (see cmake/cuda_compiler.cmake), decided once LibTorch is found.
# TorchConfig.cmake finds c10_cuda only in a CUDA build of LibTorch.
set(GH_TORCH_HAS_CUDA OFF)
if(C10_CUDA_LIBRARY)
  set(GH_TORCH_HAS_CUDA ON)
endif()
set(GH_CUDA_DEFAULT OFF)
if(GH_NVCC_FOUND AND GH_TORCH_HAS_CUDA)
  set(GH_CUDA_DEFAULT ON)
endif()
option(GH_CUDA "Link the CUDA kernels and enable --device cuda (needs nvcc and a CUDA LibTorch)"
       ${GH_CUDA_DEFAULT})
if(GH_CUDA AND NOT (GH_NVCC_FOUND AND GH_TORCH_HAS_CUDA))
  message(FATAL_ERROR "GH_CUDA=ON needs nvcc (found: ${GH_NVCC_FOUND}) and a CUDA-enabled LibTorch "
                      "(found: ${GH_TORCH_HAS_CUDA}); pass -DGH_CUDA=OFF for a CPU build")
endif()
if(GH_CUDA)
  # Everywhere, so that every torch target sees the same definitions (one shared PCH).
  add_compile_definitions(GH_WITH_CUDA)
  # NCCL process groups (model/distributed.cpp): ProcessGroupNCCL.hpp ships with a CUDA LibTorch
  # and its symbols with libtorch_cuda, but it includes nccl.h, which a pip wheel keeps in the
  # nvidia-nccl package beside torch. Without nccl.h, multi-GPU training says it needs NCCL.
  find_path(GH_NCCL_INCLUDE_DIR nccl.h
            HINTS "${TORCH_INSTALL_PREFIX}/../nvidia/nccl/include"
                  "${TORCH_INSTALL_PREFIX}/../nvidia/cu13/include" ${CUDAToolkit_INCLUDE_DIRS}
                  /usr/include)
  if(GH_NCCL_INCLUDE_DIR AND EXISTS
     "${TORCH_INSTALL_PREFIX}/include/torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp")
    set(GH_NCCL ON)
  else()
    set(GH_NCCL OFF)
  endif()
  message(STATUS "CUDA: NCCL process groups ${GH_NCCL} (nccl.h: ${GH_NCCL_INCLUDE_DIR})")
endif()
message(STATUS "CUDA: nvcc ${GH_NVCC_FOUND} (${CMAKE_CUDA_COMPILER_VERSION}), CUDA LibTorch "
               "${GH_TORCH_HAS_CUDA}, GH_CUDA ${GH_CUDA}, architectures ${CMAKE_CUDA_ARCHITECTURES}")
