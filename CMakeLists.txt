cmake_minimum_required(VERSION 3.25)
project(3dgh-cpp VERSION 0.1.0 LANGUAGES CXX)

if(NOT DEFINED CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)  # overridable, for a LibTorch whose headers need a newer one
endif()
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# C++ only: nvcc takes host-compiler flags through -Xcompiler (libcore/CMakeLists.txt).
add_compile_options("$<$<COMPILE_LANGUAGE:CXX>:-Wall;-Wextra;-Wno-unused-parameter>")
# -march=native would make binaries unportable across the farm; AVX2+FMA is common to all x86_64
# machines we target and lets the splatting loops vectorise.
option(GH_NATIVE "Compile for the host CPU (-march=native)" OFF)
if(GH_NATIVE)
  add_compile_options("$<$<COMPILE_LANGUAGE:CXX>:-march=native>")
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_compile_options("$<$<COMPILE_LANGUAGE:CXX>:-mavx2;-mfma>")
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

find_package(Eigen3 REQUIRED NO_MODULE)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
# Debian's OpenImageIOConfig.cmake names /usr/include/opencv4 as an include folder (OpenCV is not a
# dependency of ours), so we build the target from the library and header directly.
find_path(OIIO_INCLUDE_DIR OpenImageIO/imageio.h REQUIRED)
find_library(OIIO_LIBRARY OpenImageIO REQUIRED)
find_library(OIIO_UTIL_LIBRARY OpenImageIO_Util REQUIRED)
add_library(gh_oiio INTERFACE)
target_include_directories(gh_oiio INTERFACE ${OIIO_INCLUDE_DIR})
target_link_libraries(gh_oiio INTERFACE ${OIIO_LIBRARY} ${OIIO_UTIL_LIBRARY})
find_package(OpenMP REQUIRED)
find_package(CGAL REQUIRED)
find_package(OpenMesh CONFIG REQUIRED)  # CONFIG: CGAL ships a FindOpenMesh that would shadow it
include(cmake/cuda_compiler.cmake)
find_package(Torch REQUIRED)
find_package(ZLIB REQUIRED)  # snapshots: LibTorch deflates class files; we check them first
include(cmake/cuda.cmake)
find_package(GTest REQUIRED)
find_package(benchmark QUIET)

enable_testing()
# libFuzzer targets of the parsers (clang only, a build folder of their own): see fuzz/.
option(GH_FUZZ "Build only the libFuzzer targets of the parsers (needs clang)" OFF)
if(GH_FUZZ)
  add_subdirectory(fuzz)
  return()
endif()
# Without GH_FUZZ the suite lists the fuzz smoke test as skipped, saying how to build it.
add_test(NAME fuzz_parsers_skipped
         COMMAND sh -c "echo 'fuzz targets not built: configure a clang build with -DGH_FUZZ=ON (fuzz/CMakeLists.txt)'; exit 77")
set_tests_properties(fuzz_parsers_skipped PROPERTIES SKIP_RETURN_CODE 77)
add_subdirectory(viewer)  # first: libcore and the tests need where the page bundle goes
add_subdirectory(libcore)
add_subdirectory(tools)
add_subdirectory(tests)
add_subdirectory(bench)
