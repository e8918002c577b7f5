// vecset toy show | make-cases: pictures of the procedural toy world and its edit cases.
#include <cstdio>
#include <string>

#include "core/fs.h"
#include "core/image.h"
#include "core/log.h"
#include "lab/lab_cli.h"
#include "toy/cases.h"
#include "toy/samples.h"
#include "toy/world.h"

namespace {

struct ShowArgs {
  uint64_t seed = 0;
  int count = 16;
  int cols = 4;
  int size = 128;
  int resolution = 96;
  std::string family;
  std::string out;
};

struct CasesArgs {
  uint64_t seed_base = vecset::toy::kEvalSeedBase;
  int count = 16;
  int size = 64;
  int resolution = 128;
  std::string out;
};

vecset::lab::Registrar registered_toy("toy", [](CLI::App& root) {
  auto* toy =
      root.add_subcommand("toy", "procedural toy world: shapes, training samples, edit cases");
  toy->require_subcommand(1);

  auto show = std::make_shared<ShowArgs>();
  auto* s = toy->add_subcommand("show", "picture sheet of the toy shapes of consecutive seeds");
  s->add_option("--seed", show->seed, "first seed")->required();
  s->add_option("--count", show->count, "number of shapes")->check(CLI::Range(1, 1024));
  s->add_option("--cols", show->cols, "shapes per row")->check(CLI::Range(1, 64));
  s->add_option("--size", show->size, "pixels per view")->check(CLI::Range(16, 1024));
  s->add_option("--resolution", show->resolution, "mesh grid resolution")
      ->check(CLI::Range(16, 512));
  s->add_option("--family", show->family,
                "only this family (table, chair, lamp, mug, car, robot, snowman, "
                "mushroom, blob)");
  s->add_option("-o,--output", show->out, "output PNG")->required();
  s->callback([show] {
    vecset::toy::WorldOptions world;
    if (!show->family.empty()) world.families = {show->family};
    const vecset::Image sheet = vecset::toy::shape_sheet(show->seed, show->count, show->cols,
                                                         show->size, world, show->resolution);
    vecset::write_png(show->out, sheet);
    vecset::log::info("wrote ", show->out, " (", sheet.width, "x", sheet.height, ", seeds ",
                      show->seed, "..", show->seed + show->count - 1, ")");
  });

  auto cases = std::make_shared<CasesArgs>();
  auto* m =
      toy->add_subcommand("make-cases", "write toy edit cases (docs/toy-cases.md) into a folder");
  m->add_option("--seed-base", cases->seed_base,
                "first seed; held-out cases use seeds >= 1000000000 (training: [0, 1000000))");
  m->add_option("--count", cases->count, "number of cases")->check(CLI::Range(1, 100000));
  m->add_option("--size", cases->size, "view size in pixels")->check(CLI::Range(16, 2048));
  m->add_option("--resolution", cases->resolution, "mesh grid resolution")
      ->check(CLI::Range(16, 512));
  m->add_option("-o,--output", cases->out, "output folder")->required();
  m->callback([cases] {
    vecset::toy::CaseOptions opt;
    opt.image_size = cases->size;
    opt.mesh_resolution = cases->resolution;
    const auto names = vecset::toy::make_toy_cases(cases->seed_base, cases->count, cases->out, opt);
    std::printf("%zu toy cases in %s\n", names.size(), cases->out.c_str());
  });
});

}  // namespace
