#pragma once
// Shared by the fuzz targets: a finding is a crash, a sanitizer report, a timeout, or a broken
// invariant (reported with abort() so that libFuzzer saves the input).
#include <cstdio>
#include <cstdlib>

#define SAFELAND_FUZZ_CHECK(condition, what)                                   \
  do {                                                                         \
    if (!(condition)) {                                                        \
      std::fprintf(stderr, "fuzz invariant broken: %s (%s)\n", what, #condition); \
      std::abort();                                                            \
    }                                                                          \
  } while (0)
