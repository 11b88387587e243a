// Fail-fast checks for programming errors (shape mismatches, broken preconditions). Expected
// failures (bad configs, corrupt files) return absl::Status instead.
#ifndef AVDRL_COMMON_NN_CHECK_H_
#define AVDRL_COMMON_NN_CHECK_H_

#include <cstdio>
#include <cstdlib>

// Aborts with the condition and its location when `cond` is false. Always on (also in Release):
// the checks guard shapes at API boundaries, never inner loops.
#define AVDRL_CHECK(cond)                                                                 \
  do {                                                                                    \
    if (!(cond)) {                                                                        \
      std::fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond);       \
      std::abort();                                                                       \
    }                                                                                     \
  } while (false)

#endif  // AVDRL_COMMON_NN_CHECK_H_
