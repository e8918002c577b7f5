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
  Dtype dtype = Dtype::kAuto;
  Device device;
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
  cli::add_choice(cmd, "--dtype", args->dtype, parse_dtype, "dtype for --load: fp32, fp16 or bf16");
  cli::add_choice(cmd, "--device", args->device, parse_device,
                  "device for --load: cpu, cuda or cuda:N");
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
