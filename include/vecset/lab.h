// The research tier's commands (toy world, training, evaluation, benchmarks, golden parity, the
// demo) for the vecset program. Not part of the library API (<vecset/vecset.h>): its options and
// outputs serve the people who train and measure models and may change between versions.
#pragma once

namespace CLI {
class App;
}

namespace vecset::lab {

// Adds `toy`, `train`, `eval`, `bench`, `selftest` and `demo` under `root`.
void add_commands(CLI::App& root);

}  // namespace vecset::lab
