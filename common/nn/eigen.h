// Eigen, included through one place. GCC 12 warns "may be used uninitialized" inside its own
// AVX-512 intrinsics (the _mm512_undefined_ps() pass-through operand of rsqrt14/min/max) wherever
// Eigen's packet functions are inlined; the diagnostic belongs to the intrinsics headers, so it is
// silenced while they are first parsed here. Include this before anything else that may pull in
// <immintrin.h>.
#ifndef AVDRL_COMMON_NN_EIGEN_H_
#define AVDRL_COMMON_NN_EIGEN_H_

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>  // IWYU pragma: keep
#endif

#include "Eigen/Core"  // IWYU pragma: export
#include "Eigen/QR"    // IWYU pragma: export
#pragma GCC diagnostic pop

#endif  // AVDRL_COMMON_NN_EIGEN_H_
