# CUDA compiler (included before find_package(Torch), whose CUDA config may enable the language
# itself: the architectures and host compiler must be set first). Two independent switches:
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

# The CUDA switch GH_CUDA is decided in cmake/cuda.cmake, after find_package(Torch).
