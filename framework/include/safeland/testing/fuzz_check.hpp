#pragma once
/// For fuzz targets (safeland_add_fuzzer, in tree and out of tree): besides a crash, a sanitizer
/// report or a timeout, a finding is a broken invariant, reported with abort() so that libFuzzer
/// saves the input. SAFELAND_FUZZ_CHECK(condition, "what must hold").
#include <cstdio>
#include <cstdlib>

#define SAFELAND_FUZZ_CHECK(condition, what)                                   \
  do {                                                                         \
    if (!(condition)) {                                                        \
      std::fprintf(stderr, "fuzz invariant broken: %s (%s)\n", what, #condition); \
      std::abort();                                                            \
    }                                                                          \
  } while (0)
