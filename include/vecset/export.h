// VECSET_API marks what the shared library exports. The library is compiled with every symbol
// hidden (-fvisibility=hidden) and a version script, so that a program sees only the API of
// <vecset/vecset.h> and <vecset/error.h>: the internals, LibTorch's inline code and the other
// libraries linked into it stay private and cannot clash with a host's own copies.
#pragma once

#if defined(_WIN32)
#if defined(VECSET_BUILDING_LIBRARY)
#define VECSET_API __declspec(dllexport)
#else
#define VECSET_API __declspec(dllimport)
#endif
#else
#define VECSET_API __attribute__((visibility("default")))
#endif
