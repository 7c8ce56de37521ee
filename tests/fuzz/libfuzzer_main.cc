// libFuzzer's entry point for one target, chosen at compile time by
// CARF_FUZZ_TARGET_NAME (tests/fuzz/CMakeLists.txt builds one executable per
// registered target).
#include <cstdio>
#include <cstdlib>

#include "fuzz_target.h"

#ifndef CARF_FUZZ_TARGET_NAME
#error "CARF_FUZZ_TARGET_NAME must name the target"
#endif

namespace {
carf::fuzz::TargetFunction g_target = nullptr;
}

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  carf::fuzz::SetAbortOnViolation(true);
  const auto& targets = carf::fuzz::Targets();
  const auto it = targets.find(CARF_FUZZ_TARGET_NAME);
  if (it == targets.end()) {
    std::fprintf(stderr, "carf fuzz: no target named %s\n", CARF_FUZZ_TARGET_NAME);
    std::exit(2);
  }
  g_target = it->second;
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const carf::fuzz::FuzzInput input(data, size);
  g_target(input);
  return 0;
}
