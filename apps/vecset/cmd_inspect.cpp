// vecset inspect --model DIR [--load] [--json FILE]: what a model folder holds
// (vecset::describe_model).
#include <cstdio>
#include <memory>
#include <string>

#include "cli.h"

namespace {
using namespace vecset;

struct InspectArgs {
  std::string model;
  std::string json;
  std::string dtype = "f32";
  std::string device = "cpu";
  bool load = false;
};

}  // namespace

namespace vecset::cli {

void add_inspect_command(CLI::App& root) {
  auto* cmd = root.add_subcommand("inspect", "describe a TripoSG model folder");
  auto args = std::make_shared<InspectArgs>();
  cmd->add_option("--model", args->model, "model folder (transformer/, vae/, ...)")->required();
  cmd->add_flag("--load", args->load, "build every module and load its weights strictly");
  cmd->add_option("--json", args->json, "write the description as JSON");
  cmd->add_option("--dtype", args->dtype, "dtype for --load: f32, f16 or bf16");
  cmd->add_option("--device", args->device, "device for --load: cpu or cuda");
  cmd->callback([args] {
    const auto d = describe_model(args->model, args->load, args->device, args->dtype);
    std::fputs(d.text.c_str(), stdout);
    if (!args->json.empty()) {
      check_not_input(args->json, {args->model});
      save_text(args->json, d.json + "\n");
    }
  });
}

}  // namespace vecset::cli
