#pragma once
// Included first by the files of the CPU splatting loops (binning.cpp, rasterize_forward.cpp,
// rasterize_backward.cpp): compiles the rest of the file assuming finite math (no traps, NaNs or
// signed zeros), which lets GCC keep the scalar parts branch-free; projection.cpp (IEEE semantics)
// culls every Gaussian with a non-finite parameter, so only finite values reach them. The double
// vectors (64 bytes, simd.h) are passed between inline helpers only, never across an ABI boundary.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("no-trapping-math", "no-signed-zeros", "finite-math-only")
#pragma GCC diagnostic ignored "-Wpsabi"
#endif
