# libFuzzer targets for every parser (issue 22), built only with -DGH_FUZZ=ON by clang, in a build
# folder of their own (the parsers are compiled here with the sanitizers; nothing else is built):
# PNG/EXR, .npy, KRT, OBJ, mesh and Gaussian .ply, config files, manifests, dataset.json
# (parser_fuzz.cpp), pca folders and snapshots (model_fuzz.cpp, with LibTorch).
#   CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -G Ninja -DGH_FUZZ=ON
#   ninja -C build-fuzz && ctest --test-dir build-fuzz
# README.md ("Fuzzing") says how to run one target for longer.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "GH_FUZZ needs clang (libFuzzer): CC=clang-14 CXX=clang++-14 cmake ...")
endif()
# clang without its libFuzzer and sanitizer runtimes (libclang-rt-14-dev on Debian 12): nothing is
# built, and the suite lists the fuzz test as skipped, saying what to install.
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_FLAGS "-fsanitize=fuzzer,address,undefined")
set(CMAKE_REQUIRED_LINK_OPTIONS -fsanitize=fuzzer,address,undefined)
check_cxx_source_compiles([[
#include <cstddef>
#include <cstdint>
extern "C" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }
]] GH_HAVE_LIBFUZZER)
unset(CMAKE_REQUIRED_FLAGS)
unset(CMAKE_REQUIRED_LINK_OPTIONS)
if(NOT GH_HAVE_LIBFUZZER)
  message(WARNING "clang cannot link -fsanitize=fuzzer: the fuzz targets are not built")
  add_test(NAME fuzz_skipped
           COMMAND sh -c "echo 'fuzz targets not built: ${CMAKE_CXX_COMPILER} has no libFuzzer runtime (install libclang-rt-14-dev)'; exit 77")
  set_tests_properties(fuzz_skipped PROPERTIES SKIP_RETURN_CODE 77)
  return()
endif()
set(GH_FUZZ_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined -g -O1)
set(lib ${PROJECT_SOURCE_DIR}/libcore)
configure_file(${lib}/base/version.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/base/version.h @ONLY)
add_library(gh_fuzz_parsers STATIC
    ${lib}/base/camera.cpp ${lib}/base/config.cpp ${lib}/base/fileio.cpp ${lib}/base/image.cpp
    ${lib}/base/log.cpp ${lib}/base/mesh.cpp ${lib}/base/mesh_read.cpp ${lib}/base/npy.cpp
    ${lib}/base/rng.cpp ${lib}/splat/ply.cpp ${lib}/io/dataset.cpp ${lib}/io/formats.cpp)
target_include_directories(gh_fuzz_parsers PUBLIC ${lib} ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_compile_options(gh_fuzz_parsers PUBLIC ${GH_FUZZ_FLAGS} -fsanitize=fuzzer-no-link)
target_link_options(gh_fuzz_parsers PUBLIC -fsanitize=address,undefined)
target_link_libraries(gh_fuzz_parsers PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json gh_oiio
                                             OpenMeshCore)

# The pca folder and snapshot readers need LibTorch (linked as it is, without instrumentation);
# the sources they call are compiled here with the sanitizers, the renderers are stand-ins.
add_library(gh_fuzz_model STATIC
    ${lib}/geom/pca.cpp ${lib}/model/generator.cpp ${lib}/model/snapshot.cpp
    ${lib}/model/snapshot_io.cpp ${lib}/model/archive_check.cpp
    ${lib}/model/stylegan.cpp ${lib}/templates/texel_map.cpp render_stubs.cpp)
target_link_libraries(gh_fuzz_model PUBLIC gh_fuzz_parsers ${TORCH_LIBRARIES} ZLIB::ZLIB)

add_executable(gh_fuzz_make_seeds make_seeds.cpp)
target_link_libraries(gh_fuzz_make_seeds PRIVATE gh_fuzz_model)
add_test(NAME fuzz_seeds COMMAND gh_fuzz_make_seeds ${CMAKE_CURRENT_BINARY_DIR}/corpus)
set_tests_properties(fuzz_seeds PROPERTIES FIXTURES_SETUP fuzz_corpus
                                           ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0")

set(GH_FUZZ_RUNS 2000 CACHE STRING "libFuzzer runs per target in the CTest smoke test")
set(parser_targets npy krt obj ply_mesh ply_gaussians png exr config manifest dataset_json)
foreach(target ${parser_targets} pca snapshot)
  if(target IN_LIST parser_targets)
    add_executable(fuzz_${target} parser_fuzz.cpp)
    target_link_libraries(fuzz_${target} PRIVATE gh_fuzz_parsers)
  else()
    add_executable(fuzz_${target} model_fuzz.cpp)
    target_link_libraries(fuzz_${target} PRIVATE gh_fuzz_model)
  endif()
  target_compile_definitions(fuzz_${target} PRIVATE GH_FUZZ_TARGET="${target}")
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  # A fixed number of runs with a fixed seed (the same inputs every time) from the seed corpus
  # (copied, so the smoke test adds nothing to it), after every input of the regression corpus
  # (fuzz/regressions/<target>: the crashes and hangs found so far, each fixed). OpenEXR under ASan takes ~0.1 s a run, so it gets a fifth of
  # the runs; snapshots are bigger than the other inputs.
  set(runs ${GH_FUZZ_RUNS})
  set(max_len 4096)
  if(target STREQUAL "exr")
    math(EXPR runs "${GH_FUZZ_RUNS} / 5")
  elseif(target STREQUAL "snapshot")
    math(EXPR runs "${GH_FUZZ_RUNS} / 5")
    set(max_len 65536)
  endif()
  set(regressions ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${target})
  if(NOT IS_DIRECTORY ${regressions})
    set(regressions "")
  endif()
  add_test(NAME fuzz_${target}
           COMMAND sh -c "rm -rf work && mkdir work && cp ${CMAKE_CURRENT_BINARY_DIR}/corpus/${target}/* work/ && $<TARGET_FILE:fuzz_${target}> -seed=1 -runs=${runs} -timeout=20 -rss_limit_mb=4096 -max_len=${max_len} work ${regressions}"
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/run_${target})
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/run_${target})
  set_tests_properties(fuzz_${target} PROPERTIES FIXTURES_REQUIRED fuzz_corpus TIMEOUT 600
                                                 ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0")
endforeach()
