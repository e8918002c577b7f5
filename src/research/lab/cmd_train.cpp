// vecset train data | vae | dit: the vecset-tiny training pipeline (src/research/train,
// docs/training.md).
#include <torch/torch.h>

#include <cstdio>
#include <memory>
#include <string>

#include <vecset/vecset.h>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/threads.h"
#include "lab/lab_cli.h"
#include "train/dit_train.h"
#include "train/export.h"
#include "train/run.h"
#include "train/toy_data.h"
#include "train/vae_train.h"

namespace {

using namespace vecset;

struct DataArgs {
  std::string data;  // cache folder
  int64_t shapes = 0;
  uint64_t seed_begin = 0;
  int workers = 2;
};

void add_data_options(CLI::App* cmd, DataArgs& a) {
  cmd->add_option("--data", a.data, "training data folder written by `vecset train data`");
  cmd->add_option("--shapes", a.shapes, "generate this many training shapes in memory instead");
  cmd->add_option("--data-seed-begin", a.seed_begin, "first training seed for --shapes");
  cmd->add_option("--workers", a.workers, "threads for generating shapes")
      ->check(CLI::Range(1, 64));
}

train::ToyData load_data(const DataArgs& a) {
  VECSET_CHECK(a.data.empty() != (a.shapes == 0), ErrorCode::kUsage,
               "give exactly one of --data DIR and --shapes N");
  if (!a.data.empty()) {
    auto d = train::read_toy_data(a.data);
    log::info("read ", d.size(), " training shapes from ", a.data);
    return d;
  }
  train::ToyDataOptions o;
  o.seed_begin = a.seed_begin;
  o.count = a.shapes;
  o.workers = a.workers;
  log::info("generating ", a.shapes, " training shapes (seeds ", a.seed_begin, "..",
            a.seed_begin + a.shapes - 1, ")");
  return train::generate_toy_data(o);
}

void default_threads() {
  if (vecset::threads() <= 0) {
    set_cpu_threads(2);
    torch::set_num_interop_threads(1);
  }
}

void report(const char* what, const train::TrainSummary& s, const std::string& out) {
  std::printf("%s: steps %lld -> %lld in %s, last loss %.5f; run folder %s\n", what,
              static_cast<long long>(s.start_step), static_cast<long long>(s.steps),
              train::format_duration(s.seconds).c_str(), s.last_loss, out.c_str());
}

vecset::lab::Registrar registered_train("train", [](CLI::App& root) {
  auto* tr = root.add_subcommand("train", "train vecset-tiny on the procedural toy world");
  tr->require_subcommand(1);

  // --- data ---------------------------------------------------------------------------------
  auto dopt = std::make_shared<train::ToyDataOptions>();
  auto dout = std::make_shared<std::string>();
  auto* d = tr->add_subcommand("data", "sample training shapes into a cache folder (resumable)");
  d->add_option("-o,--out", *dout, "output folder")->required();
  d->add_option("--count", dopt->count, "number of shapes");
  d->add_option("--seed-begin", dopt->seed_begin, "first seed (training range [0, 1000000))");
  d->add_option("--surface-points", dopt->surface_points, "surface points per shape");
  d->add_option("--near-points", dopt->near_points, "near-surface SDF samples per shape");
  d->add_option("--uniform-points", dopt->uniform_points, "uniform SDF samples per shape");
  d->add_option("--image-size", dopt->image_size, "condition image size (pixels)");
  d->add_option("--shard-size", dopt->shard_size, "shapes per shard file");
  d->add_option("--workers", dopt->workers, "threads")->check(CLI::Range(1, 64));
  d->add_option("--max-yaw", dopt->max_yaw_deg,
                "each shape turned about +Y by a yaw uniform in +-this (degrees; 180: any side)")
      ->check(CLI::Range(0.f, 180.f));
  d->add_option("--min-tilt", dopt->min_tilt_deg,
                "then tilted about +X, uniform in [--min-tilt, --max-tilt] (degrees; positive: "
                "seen from above)")
      ->check(CLI::Range(-89.f, 89.f));
  d->add_option("--max-tilt", dopt->max_tilt_deg, "see --min-tilt")->check(CLI::Range(-89.f, 89.f));
  d->callback([dopt, dout] {
    train::write_toy_data(*dout, *dopt);
    std::printf("%lld training shapes in %s\n", static_cast<long long>(dopt->count), dout->c_str());
  });

  // --- vae ----------------------------------------------------------------------------------
  auto vo = std::make_shared<train::VaeTrainOptions>();
  auto vdata = std::make_shared<DataArgs>();
  auto vout = std::make_shared<std::string>();
  auto vresume = std::make_shared<bool>(false);
  auto* v = tr->add_subcommand("vae", "train the shape VAE (writes <out>/model/vae/)");
  v->add_option("-o,--out", *vout, "run folder")->required();
  add_data_options(v, *vdata);
  v->add_flag("--resume", *vresume,
              "continue the checkpoint in the run folder (its options win, "
              "except --steps)");
  auto* vsteps = v->add_option("--steps", vo->steps, "total updates");
  v->add_option("--batch", vo->batch, "shapes per update");
  v->add_option("--lr", vo->lr, "peak learning rate");
  v->add_option("--warmup", vo->warmup, "linear warm-up updates");
  v->add_option("--seed", vo->seed, "seed of initialisation and data draws");
  v->add_option("--checkpoint-every", vo->checkpoint_every, "updates between checkpoints");
  v->add_option("--log-every", vo->log_every, "updates between log rows");
  v->add_option("--latent-channels", vo->config.latent_channels);
  v->add_option("--heads", vo->config.num_attention_heads);
  v->add_option("--width-encoder", vo->config.width_encoder);
  v->add_option("--width-decoder", vo->config.width_decoder);
  v->add_option("--encoder-layers", vo->config.num_layers_encoder);
  v->add_option("--decoder-layers", vo->config.num_layers_decoder);
  v->add_option("--embed-frequency", vo->config.embed_frequency);
  v->add_option("--tokens", vo->num_tokens, "latent tokens per shape");
  v->add_option("--surface-points", vo->surface_points, "encoder input points per shape");
  v->add_option("--queries", vo->queries, "SDF queries per shape");
  v->add_option("--near-fraction", vo->near_fraction, "share of near-surface queries");
  v->add_option("--truncation", vo->truncation, "SDF truncation of the target (model units)");
  v->add_option("--kl-weight", vo->kl_weight);
  v->add_option("--stats-shapes", vo->stats_shapes, "shapes for the latent normalisation");
  v->add_option("--export-dtype", vo->export_dtype, "f32 or f16");
  v->add_option("--init-from", vo->init_from,
                "start from this model folder's vae/ (fresh optimizer; e.g. models/vecset-tiny)");
  v->callback([vo, vdata, vout, vresume, vsteps] {
    default_threads();
    train::VaeTrainOptions o = *vo;
    const std::string ckpt = fs::join(*vout, "checkpoint.safetensors");
    if (*vresume && fs::exists(ckpt)) {
      o = train::VaeTrainOptions::from_json(train::read_checkpoint_meta(ckpt).options);
      if (vsteps->count()) o.steps = vo->steps;
    }
    train::ToyData data = load_data(*vdata);
    report("vae", train::train_vae(*vout, data, o, *vresume), *vout);
  });

  // --- dit ----------------------------------------------------------------------------------
  auto to = std::make_shared<train::DitTrainOptions>();
  auto tdata = std::make_shared<DataArgs>();
  auto tout = std::make_shared<std::string>();
  auto tvae = std::make_shared<std::string>();
  auto tresume = std::make_shared<bool>(false);
  auto* t = tr->add_subcommand("dit", "train the DiT and its image encoder (writes <out>/model/)");
  t->add_option("-o,--out", *tout, "run folder")->required();
  t->add_option("--vae", *tvae, "model folder with the trained vae/ (a vae run's <out>/model)")
      ->required();
  add_data_options(t, *tdata);
  t->add_flag("--resume", *tresume,
              "continue the checkpoint in the run folder (its options win, "
              "except --steps)");
  auto* tsteps = t->add_option("--steps", to->steps, "total updates");
  t->add_option("--batch", to->batch, "shapes per update");
  t->add_option("--lr", to->lr, "peak learning rate");
  t->add_option("--warmup", to->warmup, "linear warm-up updates");
  t->add_option("--seed", to->seed, "seed of initialisation and data draws");
  t->add_option("--checkpoint-every", to->checkpoint_every, "updates between checkpoints");
  t->add_option("--log-every", to->log_every, "updates between log rows");
  t->add_option("--width", to->dit.width, "DiT width");
  t->add_option("--layers", to->dit.num_layers, "DiT blocks");
  t->add_option("--heads", to->dit.num_attention_heads, "DiT heads");
  t->add_option("--encoder-width", to->encoder.hidden_size, "image encoder width");
  t->add_option("--encoder-layers", to->encoder.num_hidden_layers, "image encoder layers");
  t->add_option("--encoder-heads", to->encoder.num_attention_heads, "image encoder heads");
  t->add_option("--patch", to->encoder.patch_size, "image encoder patch size");
  t->add_option("--image-size", to->image_size, "condition image size (as the data)");
  t->add_option("--tokens", to->num_tokens, "latent tokens per shape (as the VAE run)");
  t->add_option("--surface-points", to->surface_points, "encoder input points (as the VAE run)");
  t->add_option("--latent-draws", to->latent_draws, "encodings per training shape");
  t->add_option("--cond-drop", to->cond_drop, "probability of the all-zero condition");
  t->add_option("--export-dtype", to->export_dtype, "f32 or f16");
  t->add_option("--pos-init", to->pos_init,
                "encoder position table: normal (N(0, 0.02)) or sincos (2-D sin-cos, trainable)");
  t->add_option("--ema-decay", to->ema_decay,
                "keep an EMA of the weights with this decay and export it (0: off)");
  t->add_option("--schedule", to->schedule_kind,
                "cosine (decay over --steps) or constant (after warm-up; see --cooldown)");
  t->add_option("--cooldown", to->cooldown,
                "constant schedule: final updates of linear decay to the floor");
  t->add_option("--min-lr-ratio", to->min_lr_ratio, "final lr as a fraction of the peak");
  t->add_option("--align-weight", to->align_weight,
                "weight of the cross-attention alignment loss (0: off; a trained aid, "
                "docs/training.md)");
  t->add_option("--align-head", to->align_head,
                "the first head per block the alignment loss trains");
  t->add_option("--align-heads", to->align_heads,
                "how many heads per block it trains, from --align-head on (default 1)");
  t->add_option("--align-sigma-min", to->align_sigma_min, "alignment loss noise gate, lower end");
  t->add_option("--align-sigma-max", to->align_sigma_max, "alignment loss noise gate, upper end");
  t->add_option("--align-std", to->align_std, "alignment target width (patches)");
  t->add_option("--init-from", to->init_from,
                "start the DiT and encoder from this model folder (fresh optimizer)");
  t->add_option("--encoder-pretrain-steps", to->encoder_pretrain_steps,
                "pre-train the image encoder on per-patch occupancy first (0: off)");
  t->add_flag("--freeze-encoder", to->freeze_encoder,
              "keep the image encoder as it starts (pre-trained or --init-from)");
  t->callback([to, tdata, tout, tvae, tresume, tsteps] {
    default_threads();
    train::DitTrainOptions o = *to;
    const std::string ckpt = fs::join(*tout, "checkpoint.safetensors");
    if (*tresume && fs::exists(ckpt)) {
      o = train::DitTrainOptions::from_json(train::read_checkpoint_meta(ckpt).options);
      if (tsteps->count()) o.steps = to->steps;
    }
    train::ToyData data = load_data(*tdata);
    report("dit", train::train_dit(*tout, *tvae, data, o, *tresume), *tout);
  });
});

}  // namespace
