// The toy benchmark's case files, read as `vecset bench run` and `vecset toy` read them: the first
// byte picks the file (even: a case folder's case.json through read_toy_case; odd: the case index
// cases.json through list_toy_cases), the rest is the file. The case's other files are not there,
// so a case.json that is accepted ends at its first file with a refusal. Only vecset::Error is a
// clean refusal.
#include <vecset/error.h>

#include "fuzz_common.h"
#include "toy/cases.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const bool index = data[0] % 2 == 1;
  vecset::fuzz::write_input(index ? "cases.json" : "case.json", data + 1, size - 1);
  try {
    if (index)
      vecset::toy::list_toy_cases(vecset::fuzz::scratch_dir());
    else
      vecset::toy::read_toy_case(vecset::fuzz::scratch_dir());
  } catch (const vecset::Error&) {
  }
  return 0;
}
