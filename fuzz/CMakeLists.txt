# libFuzzer targets for every parser (issue 22), built only with -DGH_FUZZ=ON by clang, in a build
# folder of their own (the parsers are compiled here with the sanitizers; nothing else is built):
#   CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -G Ninja -DGH_FUZZ=ON
#   ninja -C build-fuzz && ctest --test-dir build-fuzz
# README.md ("Fuzzing") says how to run one target for longer.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "GH_FUZZ needs clang (libFuzzer): CC=clang-14 CXX=clang++-14 cmake ...")
endif()
set(GH_FUZZ_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined -g -O1)
set(lib ${PROJECT_SOURCE_DIR}/libcore)
configure_file(${lib}/base/version.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/base/version.h @ONLY)
add_library(gh_fuzz_parsers STATIC
    ${lib}/base/camera.cpp ${lib}/base/config.cpp ${lib}/base/fileio.cpp ${lib}/base/image.cpp
    ${lib}/base/log.cpp ${lib}/base/mesh.cpp ${lib}/base/mesh_read.cpp ${lib}/base/npy.cpp
    ${lib}/base/rng.cpp ${lib}/splat/ply.cpp ${lib}/teacher/dataset.cpp)
target_include_directories(gh_fuzz_parsers PUBLIC ${lib} ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_compile_options(gh_fuzz_parsers PUBLIC ${GH_FUZZ_FLAGS} -fsanitize=fuzzer-no-link)
target_link_options(gh_fuzz_parsers PUBLIC -fsanitize=address,undefined)
target_link_libraries(gh_fuzz_parsers PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json gh_oiio
                                             OpenMeshCore)

add_executable(gh_fuzz_make_seeds make_seeds.cpp)
target_link_libraries(gh_fuzz_make_seeds PRIVATE gh_fuzz_parsers)
add_test(NAME fuzz_seeds COMMAND gh_fuzz_make_seeds ${CMAKE_CURRENT_BINARY_DIR}/corpus)
set_tests_properties(fuzz_seeds PROPERTIES FIXTURES_SETUP fuzz_corpus)

set(GH_FUZZ_RUNS 2000 CACHE STRING "libFuzzer runs per target in the CTest smoke test")
foreach(target npy krt obj ply_mesh ply_gaussians png exr config manifest dataset_json)
  add_executable(fuzz_${target} parser_fuzz.cpp)
  target_compile_definitions(fuzz_${target} PRIVATE GH_FUZZ_TARGET="${target}")
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${target} PRIVATE gh_fuzz_parsers)
  # A fixed number of runs from the seed corpus (copied, so the smoke test adds nothing to it);
  # OpenEXR under ASan takes ~0.1 s a run, so it gets a fifth of them.
  set(runs ${GH_FUZZ_RUNS})
  if(target STREQUAL "exr")
    math(EXPR runs "${GH_FUZZ_RUNS} / 5")
  endif()
  add_test(NAME fuzz_${target}
           COMMAND sh -c "rm -rf work && mkdir work && cp ${CMAKE_CURRENT_BINARY_DIR}/corpus/${target}/* work/ && $<TARGET_FILE:fuzz_${target}> -runs=${runs} -timeout=20 -rss_limit_mb=4096 -max_len=4096 work"
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/run_${target})
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/run_${target})
  set_tests_properties(fuzz_${target} PROPERTIES FIXTURES_REQUIRED fuzz_corpus TIMEOUT 600
                                                 ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0")
endforeach()
