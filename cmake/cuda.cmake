# CUDA: two independent switches.
# - Whenever nvcc is found, every libcore/*/cuda/*.cu file compiles into an object library of the
#   normal build (GH_NVCC_FOUND), so a CUDA compile error fails CI even on machines without a GPU,
#   and the LibTorch glue that calls the kernels compiles in a check library (not linked).
# - GH_CUDA (default ON when nvcc and a CUDA-enabled LibTorch are both found) links the kernels into
#   libcore and defines GH_WITH_CUDA, which turns on the CUDA branches of the autograd functions.
include(CheckLanguage)
if(NOT DEFINED ENV{CUDACXX} AND NOT CMAKE_CUDA_COMPILER AND EXISTS /usr/local/cuda/bin/nvcc)
  set(ENV{CUDACXX} /usr/local/cuda/bin/nvcc)
endif()
check_language(CUDA)
set(GH_NVCC_FOUND OFF)
if(CMAKE_CUDA_COMPILER)
  # Ampere and Hopper (nvcc 13 no longer targets anything below Turing).
  if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
    set(CMAKE_CUDA_ARCHITECTURES 80 90)
  endif()
  # The host compiler must be the C++ compiler of the rest of the build (ABI, libstdc++).
  if(NOT CMAKE_CUDA_HOST_COMPILER)
    set(CMAKE_CUDA_HOST_COMPILER ${CMAKE_CXX_COMPILER})
  endif()
  enable_language(CUDA)
  set(CMAKE_CUDA_STANDARD 17)
  set(CMAKE_CUDA_STANDARD_REQUIRED ON)
  find_package(CUDAToolkit REQUIRED)
  set(GH_NVCC_FOUND ON)
  if(CCACHE_PROGRAM)
    set(CMAKE_CUDA_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  endif()
endif()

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
            HINTS "${TORCH_INSTALL_PREFIX}/../nvidia/nccl/include" ${CUDAToolkit_INCLUDE_DIRS}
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
