// vecset's version. The CMake project reads it from here, so this is the one place it is stated.
// A program can compare the header it was compiled against with the library it runs on:
//   if (vecset::version() != VECSET_VERSION_STRING) ...
#pragma once

#define VECSET_VERSION_MAJOR 0
#define VECSET_VERSION_MINOR 2
#define VECSET_VERSION_PATCH 0
#define VECSET_VERSION_STRING "0.2.0"
// One number that orders versions: major * 10000 + minor * 100 + patch.
#define VECSET_VERSION \
  (VECSET_VERSION_MAJOR * 10000 + VECSET_VERSION_MINOR * 100 + VECSET_VERSION_PATCH)
