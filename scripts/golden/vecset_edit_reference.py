#!/usr/bin/env python3
"""Writes the VecSet-Edit reference data in tests/data/golden/vecset_edit/ from the authors' code.

The edit is run through BlueDyee/VecSet-Edit's own functions (`attend_2d`, `attend_self`,
`TripoSGPipeline.prune_latent_edit_v2`, `mesh2latent`, the TripoSG package it ships), unmodified,
on CPU, at small random configs, on inputs this script writes first: surface samples of a shape,
the source view I_S, the edited view I_E and the mask as PNG files, the camera, and every random
draw as a saved tensor. What each stage computed is read from the running code (locals of the
authors' functions, the values their helpers return) and saved next to the inputs, for
`ParityEdit.*` in tests/edit/parity_edit_test.cpp.

    /usr/bin/python3 scripts/golden/vecset_edit_reference.py \
        --vecset-edit VSE --diffusers DIFFUSERS/src --hub HUB/src --dinov2 DINOV2 [--out DIR]

VSE: a checkout of BlueDyee/VecSet-Edit (the folder holding vecset_edit_functions.py);
DIFFUSERS/src and HUB/src: the folders holding the `diffusers` (v0.32.2) and `huggingface_hub`
(v0.27.1) packages; DINOV2: a checkout of facebookresearch/dinov2 (the folder holding `dinov2`).
Needs Debian's python3-torch (1.13), python3-numpy, python3-pil, python3-tqdm,
python3-filelock, python3-requests, python3-regex, python3-packaging, python3-yaml; nothing else.
The shims, each with why it leaves the maths alone, are listed in the README of the output folder
(tests/data/golden/vecset_edit/README.md) and marked `# SHIM` below.
"""

import argparse
import importlib
import inspect
import importlib.machinery
import json
import math
import os
import shutil
import struct
import sys
import tempfile
import types

import numpy
import torch
import torch.nn.functional as F
from PIL import Image, ImageDraw

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, "..", ".."))

# The code this data comes from (the sources are fetched, never committed).
PINS = {
    "BlueDyee/VecSet-Edit": "c01b025c0715abfd08ad88daaddc81d4a7759ccf",
    "huggingface/diffusers": "v0.32.2 = 560fb5f4d65b8593c13e4be50a59b1fd9c2d9992",
    "huggingface/huggingface_hub": "v0.27.1 = 80edbb2b6ae3b0766d870278276393c015eb6979",
    "facebookresearch/dinov2": "b8931f7bf91576930313be2c6d6af376033b35f0",
}

TOKENS = 64  # T latent tokens (the script's 2048; see the README)
SURFACE_POINTS = 1024  # Np surface samples (the script's 204800)
VIEW = 96  # PNG size of I_S, I_E and the mask
DIT_CONFIG = {  # TripoSGDiTModel: 21 blocks as released (the code observes blocks 0..19)
    "cross_attention_2_dim": None,
    "cross_attention_dim": 32,
    "in_channels": 8,
    "num_attention_heads": 4,
    "num_layers": 21,
    "use_cross_attention_2": False,
    "width": 32,
}
DIT_SEED = 1101
QK_NORM = 1.0  # q/k RMS-norm weights QK_NORM + N(0, 0.2^2): seeds well below N (README)
DINO_CONFIG = {  # transformers Dinov2Config fields; 224 / 14 = 16 x 16 patches, as released
    "model_type": "dinov2",
    "hidden_size": 32,
    "num_hidden_layers": 2,
    "num_attention_heads": 4,
    "mlp_ratio": 4,
    "patch_size": 14,
    "image_size": 224,
    "num_channels": 3,
    "qkv_bias": True,
    "layer_norm_eps": 1e-06,
    "layerscale_value": 1.0,
    "hidden_act": "gelu",
    "use_swiglu_ffn": False,
    "drop_path_rate": 0.0,
    "hidden_dropout_prob": 0.0,
    "attention_probs_dropout_prob": 0.0,
}
DINO_SEED = 1102
PREPROCESSOR = {  # the released feature_extractor_dinov2/preprocessor_config.json
    "crop_size": {"height": 224, "width": 224},
    "do_center_crop": True,
    "do_convert_rgb": True,
    "do_normalize": True,
    "do_rescale": True,
    "do_resize": True,
    "image_mean": [0.485, 0.456, 0.406],
    "image_processor_type": "BitImageProcessor",
    "image_std": [0.229, 0.224, 0.225],
    "resample": 3,
    "rescale_factor": 0.00392156862745098,
    "size": {"shortest_edge": 256},
}

# Each case: the mask (a shape in relative view coordinates), the camera elevation in radians
# (the script's --elevation; azimuth 0), RePaint strength, the copies of V_E in the edit's token
# list (the script's 3; 1 = duplication off) and the seed of its own draws.
CASES = [
    {"name": "head_small", "mask": ("ellipse", (0.34, 0.10, 0.66, 0.42)), "elevation": 0.0,
     "strength": 0.9, "duplicate": 3, "seed": 11},
    {"name": "side_large", "mask": ("rect", (0.48, 0.22, 0.96, 0.92)), "elevation": 0.25,
     "strength": 0.7, "duplicate": 3, "seed": 12},
    {"name": "base_nodup", "mask": ("ellipse", (0.08, 0.50, 0.56, 0.96)), "elevation": -0.2,
     "strength": 0.5, "duplicate": 1, "seed": 13},
]


# ------------------------------------------------------------------------------------------------
# safetensors (pure Python: the package is compiled and not in Debian 12)

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from safetensors_io import read_safetensors, write_safetensors  # noqa: E402


# ------------------------------------------------------------------------------------------------
# Shims and stand-ins for packages that cannot be installed here

def textbook_attention(q, k, v, attn_mask=None, dropout_p=0.0, is_causal=False, scale=None):
    # SHIM: torch 1.13 has no F.scaled_dot_product_attention.
    assert attn_mask is None and dropout_p == 0.0 and not is_causal and scale is None
    w = torch.softmax((q @ k.transpose(-2, -1)) / math.sqrt(q.shape[-1]), dim=-1)
    return w @ v


class Absent:
    """A name of a package that is not installed and never used on the reference's path: any call
    raises, so nothing that stands in for it can take part in a result."""

    def __init__(self, name):
        self._name = name

    def __getattr__(self, a):
        if a.startswith("__"):
            raise AttributeError(a)
        return Absent(f"{self._name}.{a}")

    def __getitem__(self, k):
        return Absent(f"{self._name}[...]")

    def __call__(self, *a, **k):
        raise RuntimeError(f"{self._name} was called, but it is an import-only stand-in")

    def __mro_entries__(self, bases):
        return (object,)


class NoOp:
    """Plotting stand-in (matplotlib): every call does nothing and returns another NoOp."""

    def __getattr__(self, a):
        if a.startswith("__"):
            raise AttributeError(a)
        return NoOp()

    def __call__(self, *a, **k):
        return NoOp()

    def __iter__(self):
        return iter((NoOp(), NoOp()))


def stub_module(name, attrs=None, noop=False):
    m = types.ModuleType(name)
    for k, v in (attrs or {}).items():
        setattr(m, k, v)
    m.__getattr__ = (lambda a: NoOp()) if noop else (lambda a, _n=name: Absent(f"{_n}.{a}"))
    m.__path__ = []  # a package, so that submodules import
    m.__spec__ = importlib.machinery.ModuleSpec(name, None, is_package=True)
    sys.modules[name] = m
    return m


class _Trimesh:  # a type, for `isinstance(x, trimesh.Trimesh)` (always False here)
    pass


class Geometry:
    """What `trimesh.sample.sample_surface` returns for the visualisation decode inside attend_2d
    (its result is only drawn): the case's surface samples."""
    xyz = None


def fps_torch_cluster(src, batch=None, ratio=0.5, random_start=True, batch_size=None):
    """SHIM: torch_cluster.fps (compiled, not in Debian), re-stated from its CPU kernel: per batch
    item, start at the first point (random_start is False in eval), then repeatedly take the point
    farthest (squared distance, first index on ties) from those chosen; ceil(n * ratio) points."""
    assert not random_start
    if batch is None:
        batch = torch.zeros(src.shape[0], dtype=torch.long)
    out = []
    for b in torch.unique(batch).tolist():
        idx = torch.nonzero(batch == b).flatten()
        y = src[idx]
        n = y.shape[0]
        count = int(math.ceil(n * ratio))
        chosen = [0]
        dist = (y - y[0]).pow(2).sum(1)
        for _ in range(1, count):
            a = int(torch.argmax(dist))
            chosen.append(a)
            dist = torch.minimum(dist, (y - y[a]).pow(2).sum(1))
        out.append(idx[torch.tensor(chosen)])
    return torch.cat(out)


def _cpu(d):
    if isinstance(d, str) and d.startswith("cuda"):
        return "cpu"
    if isinstance(d, torch.device) and d.type == "cuda":
        return torch.device("cpu")
    return d


def install_environment(paths):
    F.scaled_dot_product_attention = textbook_attention
    # SHIM: the authors' code names the device "cuda" in a few places (`.to("cuda")`, `.cuda()`);
    # there is no GPU here, so those names mean the CPU. Placement only.
    to = torch.Tensor.to

    def to_cpu(self, *a, **k):
        a = tuple(_cpu(x) for x in a)
        if "device" in k:
            k["device"] = _cpu(k["device"])
        return to(self, *a, **k)

    torch.Tensor.to = to_cpu
    # SHIM: names torch 1.13 lacks that diffusers only lists in a tuple of quantisation dtypes.
    for n in ("float8_e4m3fn", "float8_e5m2") + tuple(f"uint{i}" for i in range(1, 8)):
        if not hasattr(torch, n):
            setattr(torch, n, f"torch.{n} (absent in torch 1.13)")
    # SHIM: torch.compiler.disable (torch >= 2.1) decorates the pipeline's progress_bar; here it is
    # the identity, as it is outside torch.compile.
    if not hasattr(torch, "compiler"):
        torch.compiler = types.SimpleNamespace(disable=lambda fn=None, recursive=True: fn)
    torch.Tensor.cuda = lambda self, *a, **k: self
    # Import-only stand-ins: packages the modules import but whose names are never called on the
    # reference's path (Absent raises if they are).
    stub_module("transformers")
    stub_module("trimesh", {"Trimesh": _Trimesh, "Scene": type("Scene", (), {})})
    sample = stub_module("trimesh.sample")
    sample.sample_surface = lambda mesh, count, seed=None: (Geometry.xyz.numpy(), None)
    sys.modules["trimesh"].sample = sample
    for name in ["diso", "jaxtyping", "omegaconf", "typeguard", "sklearn", "sklearn.neighbors",
                 "sklearn.cluster", "scipy", "scipy.spatial", "scipy.ndimage", "skimage",
                 "skimage.measure", "skimage.morphology", "plotly", "plotly.graph_objects",
                 "plotly.offline", "cv2", "torchvision", "torchvision.transforms",
                 "torchvision.transforms.functional", "nvdiffrast", "nvdiffrast.torch", "imageio",
                 "seaborn", "einops", "safetensors", "safetensors.torch"]:
        stub_module(name)
    for name in ["matplotlib", "matplotlib.pyplot", "matplotlib.patches", "matplotlib.cm"]:
        stub_module(name, noop=True)
    stub_module("torch_cluster", {"fps": fps_torch_cluster})
    for p in (paths.hub, paths.diffusers, paths.vecset_edit, paths.dinov2):
        sys.path.insert(0, p)
    sys.path.insert(0, HERE)


# ------------------------------------------------------------------------------------------------
# Random draws: the unseeded ones are given, the seeded ones recorded; a replay feeds them all back


class Draws:
    def __init__(self):
        self.given = []  # for generator=None draws, in order
        self.recorded = []  # (shape, tensor) of every draw, in order
        self.replay = None  # when set: the draws to feed back, in order

    def randn_tensor(self, original):
        def draw(shape, generator=None, device=None, dtype=None, layout=None):
            # SHIM: diffusers' randn_tensor. A draw with a generator (the authors' seeded CPU
            # generators) is taken from that generator as the original does and recorded; an
            # unseeded draw (the posterior sample) returns the given tensor; a replay returns the
            # recorded draw. Only where the numbers come from changes, not how they are used.
            if self.replay is not None:
                t = self.replay.pop(0)
                assert list(t.shape) == list(shape), (t.shape, shape)
                return t.to(dtype)
            if generator is None:
                t = self.given.pop(0)
                assert list(t.shape) == list(shape), (t.shape, shape)
            else:
                t = original(shape, generator=generator, device=device, dtype=torch.float32)
            self.recorded.append(t.clone())
            return t.to(dtype)
        return draw


class GivenRng:
    """SHIM: `np.random.default_rng(None).choice(Np, 4T, replace)` in the VAE's _sample_features
    (unseeded) returns the case's given candidate indices."""

    def __init__(self, owner):
        self.owner = owner

    def choice(self, n, size, replace=True):
        idx = self.owner.candidates
        assert n == SURFACE_POINTS and size == idx.numel() and not replace, (n, size, replace)
        return idx.numpy()


class NumpyFor:
    """The `np` seen by the VAE module: numpy, except random.default_rng (GivenRng)."""

    def __init__(self, owner):
        self.random = types.SimpleNamespace(default_rng=lambda seed=None: GivenRng(owner))

    def __getattr__(self, a):
        return getattr(numpy, a)


# ------------------------------------------------------------------------------------------------
# Recording what the authors' functions compute (observation only)

class LocalsRecorder:
    """Snapshots named locals of one function's frames whenever they are (re)bound, with some
    context locals, through sys.settrace. Observes; changes nothing."""

    active = {}  # code object -> recorder (one trace function serves them all)

    def __init__(self, func, watch, context=()):
        self.code = inspect.unwrap(func).__code__
        self.watch, self.context = watch, context
        self.events = []  # (name, value, {context})
        self.final = []  # the locals at each return

    def __enter__(self):
        if not LocalsRecorder.active:
            sys.settrace(LocalsRecorder._dispatch)
        LocalsRecorder.active[self.code] = self
        return self

    def __exit__(self, *a):
        del LocalsRecorder.active[self.code]
        if not LocalsRecorder.active:
            sys.settrace(None)

    @staticmethod
    def _dispatch(frame, event, arg):
        r = LocalsRecorder.active.get(frame.f_code)
        if r is None:
            return None
        r.last = {}
        return r._local

    def _local(self, frame, event, arg):
        if event not in ("line", "return"):
            return self._local
        loc = frame.f_locals
        for n in self.watch:
            if n in loc and self.last.get(n) is not loc[n]:
                self.last[n] = loc[n]  # keeps it alive: a later object cannot reuse its id
                ctx = {c: snap(loc[c]) for c in self.context if c in loc}
                self.events.append((n, snap(loc[n]), ctx))
        if event == "return":
            self.final.append({k: snap(v) for k, v in loc.items()
                               if isinstance(v, (torch.Tensor, list, int, float))})
        return self._local


def snap(v):
    if isinstance(v, torch.Tensor):
        return v.detach().clone()
    if isinstance(v, list):
        return [snap(x) for x in v]
    return v


class CallRecorder:
    """Wraps a module-level function: records its arguments' lengths and its results."""

    def __init__(self, module, name):
        self.module, self.name = module, name
        self.original = getattr(module, name)
        self.calls = []

    def __enter__(self):
        def wrapper(*a, **k):
            out = self.original(*a, **k)
            self.calls.append(tuple(snap(x) for x in out))
            return out
        setattr(self.module, self.name, wrapper)
        return self

    def __exit__(self, *a):
        setattr(self.module, self.name, self.original)


# ------------------------------------------------------------------------------------------------
# Models

def random_dit_weights(model, seed):
    """Random init in sorted key order (float64 draws, stored as float32): linear weights
    N(0, 1/fan_in) (to_q/to_k x1.7), q/k RMS-norm weights QK_NORM + N(0, 0.2^2), other norm
    weights 1 + N(0, 0.1^2), biases N(0, 0.05^2): the backbone golden's recipe but for QK_NORM."""
    gen = torch.Generator().manual_seed(seed)
    out = {}
    for key, p in sorted(model.state_dict().items()):
        z = torch.randn(p.shape, generator=gen, dtype=torch.float64)
        if key.endswith(".bias"):
            t = 0.05 * z
        elif ("norm_q" in key or "norm_k" in key) and key.endswith(".weight"):
            t = QK_NORM + 0.2 * z
        elif "norm" in key and key.endswith(".weight"):
            t = 1.0 + 0.1 * z
        elif key.endswith(".weight") and p.dim() == 2:
            t = z / math.sqrt(p.shape[1])
            if ".to_q." in key or ".to_k." in key:
                t = 1.7 * t
        else:
            raise KeyError(f"no init rule for {key} {tuple(p.shape)}")
        out[key] = t.float()
    return out


class DinoEncoder(torch.nn.Module):
    """The pipeline's `image_encoder_dinov2`: facebookresearch/dinov2's DinoVisionTransformer with
    the output of transformers' Dinov2Model (last_hidden_state = the final LayerNorm over CLS and
    patch tokens). transformers is not installable here; see the README."""

    def __init__(self, vit):
        super().__init__()
        self.vit = vit

    @property
    def device(self):  # DiffusionPipeline.device asks its modules in a set's order
        return next(self.parameters()).device

    def forward(self, pixel_values):
        f = self.vit.forward_features(pixel_values)
        h = torch.cat([f["x_norm_clstoken"].unsqueeze(1), f["x_norm_patchtokens"]], dim=1)
        return types.SimpleNamespace(last_hidden_state=h)


class BitProcessor:
    """The pipeline's `feature_extractor_dinov2`: transformers' BitImageProcessor with the released
    config, re-stated (transformers is not installable here): RGB, PIL bicubic resize of the
    shorter side to 256 (longer side int(256 * long / short)), centre crop 224 at
    ((H - 224) // 2, (W - 224) // 2), x * (1/255) in float64 then float32, (x - mean) / std in
    float32, NCHW."""

    def __init__(self, dtype=numpy.float32):
        self.dtype = dtype

    def __call__(self, image, return_tensors="pt"):
        c = PREPROCESSOR
        img = image.convert("RGB")
        w, h = img.size
        s = c["size"]["shortest_edge"]
        if w <= h:
            size = (s, int(s * h / w))
        else:
            size = (int(s * w / h), s)
        img = img.resize(size, resample=Image.BICUBIC)
        a = numpy.asarray(img)
        ch, cw = c["crop_size"]["height"], c["crop_size"]["width"]
        top, left = (a.shape[0] - ch) // 2, (a.shape[1] - cw) // 2
        a = a[top:top + ch, left:left + cw]
        a = (a.astype(numpy.float64) * c["rescale_factor"]).astype(self.dtype)
        mean = numpy.array(c["image_mean"], dtype=self.dtype)
        std = numpy.array(c["image_std"], dtype=self.dtype)
        a = (a - mean) / std
        pv = torch.from_numpy(numpy.ascontiguousarray(a.transpose(2, 0, 1)[None]))
        return types.SimpleNamespace(pixel_values=pv)


def build_models(out_dir):
    from triposg.models.autoencoders import TripoSGVAEModel
    from triposg.models.transformers import TripoSGDiTModel
    from triposg.schedulers import RectifiedFlowScheduler
    import dinov2_reference
    from dinov2.models import vision_transformer as vits

    golden = os.path.join(REPO, "tests", "data", "golden", "triposg")
    with open(os.path.join(golden, "vae", "config.json")) as f:
        vae = TripoSGVAEModel.from_config(json.load(f))
    vae.load_state_dict(read_safetensors(os.path.join(golden, "vae", "weights.safetensors")),
                        strict=True)
    dit = TripoSGDiTModel.from_config(DIT_CONFIG)
    dit_w = random_dit_weights(dit, DIT_SEED)
    dit.load_state_dict(dit_w, strict=True)
    with open(os.path.join(golden, "scheduler", "scheduler_config.json")) as f:
        sched_cfg = json.load(f)
    c = DINO_CONFIG
    n = c["image_size"] // c["patch_size"]
    hf = dinov2_reference.hf_weights(c["hidden_size"], c["num_hidden_layers"],
                                     c["hidden_size"] * c["mlp_ratio"], 1 + n * n,
                                     c["patch_size"], torch.Generator().manual_seed(DINO_SEED))
    vit = vits.DinoVisionTransformer(
        img_size=c["image_size"], patch_size=c["patch_size"], embed_dim=c["hidden_size"],
        depth=c["num_hidden_layers"], num_heads=c["num_attention_heads"],
        mlp_ratio=c["mlp_ratio"], qkv_bias=c["qkv_bias"], init_values=c["layerscale_value"],
        block_chunks=0, interpolate_offset=0.1, interpolate_antialias=False)
    vit.load_state_dict(dinov2_reference.to_dinov2(hf, c["num_hidden_layers"]), strict=True)

    if out_dir:  # the model folder vecset loads (vae/ and scheduler/ link to the backbone golden)
        m = os.path.join(out_dir, "model")
        for sub in ("transformer", "image_encoder_dinov2", "feature_extractor_dinov2"):
            os.makedirs(os.path.join(m, sub), exist_ok=True)
        dit.save_config(os.path.join(m, "transformer"))
        write_safetensors(os.path.join(m, "transformer", "weights.safetensors"), dit_w)
        with open(os.path.join(m, "image_encoder_dinov2", "config.json"), "w") as f:
            json.dump(c, f, indent=2)
            f.write("\n")
        write_safetensors(os.path.join(m, "image_encoder_dinov2", "model.safetensors"), hf)
        with open(os.path.join(m, "feature_extractor_dinov2", "preprocessor_config.json"),
                  "w") as f:
            json.dump(PREPROCESSOR, f, indent=2)
            f.write("\n")
        for sub in ("vae", "scheduler"):
            link = os.path.join(m, sub)
            if os.path.lexists(link):
                os.remove(link)
            os.symlink(os.path.join("..", "..", "triposg", sub), link)
    return vae.eval(), dit.eval(), sched_cfg, vit.eval()


def make_pipeline(models, dtype):
    from triposg.pipelines.pipeline_triposg import TripoSGPipeline
    from triposg.schedulers import RectifiedFlowScheduler
    vae, dit, sched_cfg, vit = models
    import copy
    vae, dit, vit = (copy.deepcopy(m).to(dtype) for m in (vae, dit, vit))
    return TripoSGPipeline(
        vae=vae, transformer=dit, scheduler=RectifiedFlowScheduler.from_config(sched_cfg),
        image_encoder_dinov2=DinoEncoder(vit),
        feature_extractor_dinov2=BitProcessor(numpy.float32 if dtype == torch.float32
                                              else numpy.float64))


# ------------------------------------------------------------------------------------------------
# Inputs of a case

def shape_samples(seed):
    """Np area-weighted samples with unit normals of a body (ellipsoid) and a head (sphere) in the
    Edit3D-Bench frame ([-0.5, 0.5]^3, +Y up, front +Z)."""
    gen = torch.Generator().manual_seed(seed)
    parts = [((0.0, -0.12, 0.0), (0.36, 0.24, 0.28)), ((0.0, 0.25, 0.06), (0.15, 0.15, 0.15))]
    n_head = SURFACE_POINTS // 4
    pts, nrm = [], []
    for (c, r), n in zip(parts, (SURFACE_POINTS - n_head, n_head)):
        d = torch.randn(n, 3, generator=gen, dtype=torch.float64)
        d = d / d.norm(dim=1, keepdim=True)
        r = torch.tensor(r, dtype=torch.float64)
        p = torch.tensor(c, dtype=torch.float64) + d * r
        g = d / r
        pts.append(p)
        nrm.append(g / g.norm(dim=1, keepdim=True))
    return torch.cat([torch.cat(pts), torch.cat(nrm)], dim=1).float()


def draw_views(case):
    """I_S (RGBA: object over transparency, soft edges), I_E (RGB: the head replaced, on white
    with a little noise) and the mask (L, values 0 and 255), VIEW x VIEW."""
    k = 4
    big = VIEW * k

    def box(x0, y0, x1, y1):
        return [x0 * big, y0 * big, x1 * big, y1 * big]

    def scene(edited):
        im = Image.new("RGBA", (big, big), (0, 0, 0, 0))
        d = ImageDraw.Draw(im)
        d.ellipse(box(0.14, 0.42, 0.86, 0.86), fill=(214, 120, 40, 255))
        d.ellipse(box(0.36, 0.30, 0.64, 0.52), fill=(180, 90, 30, 255))
        if edited:
            d.rectangle(box(0.36, 0.08, 0.64, 0.36), fill=(40, 90, 200, 255))
            d.polygon([(0.40 * big, 0.08 * big), (0.46 * big, 0.0), (0.50 * big, 0.08 * big)],
                      fill=(30, 60, 160, 255))
        else:
            d.ellipse(box(0.35, 0.10, 0.65, 0.40), fill=(240, 210, 60, 255))
            d.ellipse(box(0.46, 0.22, 0.54, 0.30), fill=(250, 140, 20, 255))
        return im.resize((VIEW, VIEW), resample=Image.LANCZOS)

    source = scene(False)
    rgba = scene(True)
    white = Image.new("RGB", (VIEW, VIEW), (255, 255, 255))
    white.paste(rgba, mask=rgba.split()[3])
    rng = numpy.random.default_rng(case["seed"])
    a = numpy.asarray(white).astype(numpy.int16) + rng.integers(-3, 4, (VIEW, VIEW, 3))
    edited = Image.fromarray(numpy.clip(a, 0, 255).astype(numpy.uint8), "RGB")
    mask = Image.new("L", (VIEW, VIEW), 0)
    kind, (x0, y0, x1, y1) = case["mask"]
    d = ImageDraw.Draw(mask)
    (d.ellipse if kind == "ellipse" else d.rectangle)(
        [x0 * VIEW, y0 * VIEW, x1 * VIEW, y1 * VIEW], fill=255)
    return source, edited, mask


def write_inputs(case, folder):
    os.makedirs(folder, exist_ok=True)
    source, edited, mask = draw_views(case)
    for im, name in ((source, "source.png"), (edited, "edited.png"), (mask, "mask.png")):
        im.save(os.path.join(folder, name), optimize=False, compress_level=9)
    gen = torch.Generator().manual_seed(1000 + case["seed"])
    C = 8
    return {
        "surface": shape_samples(case["seed"]),
        "camera": torch.tensor([0.0, case["elevation"]], dtype=torch.float32),
        "draw.candidates": torch.randperm(SURFACE_POINTS, generator=gen)[:4 * TOKENS].clone(),
        "draw.posterior_eps": torch.randn(1, TOKENS, C, generator=gen),
    }


# ------------------------------------------------------------------------------------------------
# One run of the authors' code on a case


def euler_xyz(ai, aj, ak):
    """trimesh.transformations.euler_matrix(ai, aj, ak, "sxyz")[:3, :3] = Rz(ak) Ry(aj) Rx(ai)."""
    ci, si, cj, sj, ck, sk = (math.cos(ai), math.sin(ai), math.cos(aj), math.sin(aj),
                              math.cos(ak), math.sin(ak))
    rx = torch.tensor([[1, 0, 0], [0, ci, -si], [0, si, ci]], dtype=torch.float64)
    ry = torch.tensor([[cj, 0, sj], [0, 1, 0], [-sj, 0, cj]], dtype=torch.float64)
    rz = torch.tensor([[ck, -sk, 0], [sk, ck, 0], [0, 0, 1]], dtype=torch.float64)
    return rz @ ry @ rx


def run_case(case, inputs, folder, models, dtype, replay=None):
    import vecset_edit_functions as vef
    from triposg.pipelines import pipeline_triposg as ppl
    from triposg.models.autoencoders import autoencoder_kl_triposg as vae_mod
    from triposg.models.autoencoders import vae as dist_mod

    pipe = make_pipeline(models, dtype)
    pipe.set_progress_bar_config(disable=True)
    draws = Draws()
    draws.given = [inputs["draw.posterior_eps"].clone()]
    draws.replay = [t.clone() for t in replay] if replay is not None else None

    class Owner:
        candidates = inputs["draw.candidates"]

    # SHIM (draws): see Draws.randn_tensor and GivenRng.
    originals = (ppl.randn_tensor, dist_mod.randn_tensor, vae_mod.np)
    ppl.randn_tensor = draws.randn_tensor(originals[0])
    dist_mod.randn_tensor = draws.randn_tensor(originals[1])
    vae_mod.np = NumpyFor(Owner)
    # Visualisation only: attend_2d's attention-cloud writer (its result is never read back).
    vef.VAEvisualizationControl = lambda *a, **k: types.SimpleNamespace(
        register=lambda m: None, unregister=lambda: None)
    tmp = tempfile.mkdtemp(prefix="vecset_edit_ref_")
    try:
        with torch.no_grad():
            # vecset_edit.py, steps 2-4: source = Ry(-az) Rx(-el) mesh, reference = Ry(az) source,
            # x2, then mesh2latent (surface samples: rows of the sampled mesh, rotated alike).
            az, el = (float(x) for x in inputs["camera"])
            R = euler_xyz(0, az, 0) @ euler_xyz(-el, -az, 0)
            s = inputs["surface"].double()
            surface = torch.cat([s[:, :3] @ R.T * 2.0, s[:, 3:] @ R.T], 1).to(dtype)[None]
            Geometry.xyz = surface[0, :, :3].float()
            with LocalsRecorder(vae_mod.TripoSGVAEModel._encode, ["sampled_x"]) as enc_rec:
                init_latent = vef.mesh2latent(pipe, surface, num_tokens=TOKENS)
            # vecset_edit.py, step 5: the images.
            mask = Image.open(os.path.join(folder, "mask.png")).convert("L")
            rendered = Image.open(os.path.join(folder, "source.png"))
            if rendered.mode == "RGBA":
                bg = Image.new("RGB", rendered.size, (255, 255, 255))
                bg.paste(rendered, mask=rendered.split()[3])
                rendered = bg
            else:
                rendered = rendered.convert("RGB")
            edited = Image.open(os.path.join(folder, "edited.png")).convert("RGB")
            cond_s, _ = pipe.encode_image(rendered, pipe.device, 1)
            cond_e, _ = pipe.encode_image(edited, pipe.device, 1)
            # Step 6: token seeding.
            watch = ["attentive_idx_list", "sel_kl_sample", "token_mask"]
            context = ["step", "kl_strength", "block_idx"]
            with LocalsRecorder(vef.attend_2d, watch, context) as seed_rec:
                selected = vef.attend_2d(
                    pipe_3d=pipe, mesh=None, latent=init_latent, image=rendered, mask_image=mask,
                    sd_str=0.5, top_k_percent=0.2, k_attentive=8,
                    output_dir=os.path.join(tmp, "attend_2d"), point="surface")
            # Step 7: token gating.
            with LocalsRecorder(vef.attend_self, [], []) as gate_rec:
                spatial, tokens_freq = vef.attend_self(
                    pipe_3d=pipe, latent=init_latent, image=rendered, selected_tokens=selected,
                    sd_str=0.2, guidance_scale=7.5, seed=50, cut_off_p=0.5, plot_fig=True,
                    output_dir=os.path.join(tmp, "attend_self"))
            # Step 9: [V_P ; V_E ; V_E ; V_E] (range(2048) of the script is range(T) here).
            spatial_tokens = spatial.tolist()
            spatial_latent = init_latent[:, spatial_tokens, :].clone()
            unspatial = list(set(range(TOKENS)) - set(spatial_tokens))
            unspatial_latent = init_latent[:, unspatial, :].clone()
            parts = [unspatial_latent] + [spatial_latent.clone()
                                          for _ in range(case["duplicate"])]
            new_input = torch.cat(parts, dim=1)
            fix = list(range(0, unspatial_latent.shape[1]))
            # Step 10: RePaint with pruning.
            with LocalsRecorder(ppl.attention2d, ["attentive_idx_list"], []) as prune_layers, \
                    CallRecorder(ppl, "attention_self") as self_calls, \
                    CallRecorder(ppl, "attention2d") as seed_calls, \
                    LocalsRecorder(ppl.TripoSGPipeline.prune_latent_edit_v2,
                                   ["flex_tokens_to_remove"], ["i"]) as prune_rec:
                edited_latent, debug = vef.prune_latent_edit_v2(
                    generator=torch.Generator(device=pipe.device).manual_seed(42),
                    pipe_3d=pipe, latents=new_input, image=edited, mask_image=mask,
                    fix_tokens=fix, num_inference_steps=50, guidance=7.5,
                    strength=case["strength"], debug_dict={"latents_history": True},
                    step_pruning=5, k_attentive=8, top_k_percent=0.2, threshold_percent=0.1)
            # Step 11 decodes on a dense grid; the data keeps the field on a small one.
            g = torch.linspace(-0.95, 0.95, 7, dtype=torch.float64)
            grid = torch.stack(torch.meshgrid(g, g, g, indexing="ij"), -1).reshape(1, -1, 3)
            sdf = pipe.vae.decode(edited_latent, sampled_points=grid.to(dtype)).sample
            posterior = pipe.vae.encode(surface, num_tokens=TOKENS).latent_dist
    finally:
        ppl.randn_tensor, dist_mod.randn_tensor, vae_mod.np = originals
        shutil.rmtree(tmp, ignore_errors=True)

    f32 = lambda t: t.detach().to(torch.float32).contiguous()  # noqa: E731
    i64 = lambda t: torch.as_tensor(t).to(torch.int64).flatten().contiguous()  # noqa: E731
    # Seeding: per step, the 20 blocks' sharpness and the 8 chosen; per chosen block its scores.
    steps = sorted({c["step"] for n, v, c in seed_rec.events if n == "attentive_idx_list"})
    layer_kl, layers, block_score = [], [], []
    for st in steps:
        ev = [(v, c) for n, v, c in seed_rec.events
              if n == "attentive_idx_list" and c["step"] == st and isinstance(v, list)]
        v, c = ev[-1]
        layer_kl.append(c["kl_strength"])
        layers.append(v)
        per = {c2["block_idx"]: v2 for n2, v2, c2 in seed_rec.events
               if n2 == "sel_kl_sample" and c2["step"] == st}
        block_score.append(torch.stack([per[b] for b in v]))
    final_seed = seed_rec.final[-1]
    final_gate = gate_rec.final[-1]
    conflict, conflict_score = self_calls.calls[0]
    cond_tokens, cond_score = self_calls.calls[1]
    seed_tokens, seed_score, prune_kl = seed_calls.calls[0]
    removed = [v for n, v, c in prune_rec.events if n == "flex_tokens_to_remove"]
    history = debug["latents_history"]
    rec = {
        "enc.surface": f32(surface),
        "enc.posterior_mean": f32(posterior.mean),
        "enc.latent": f32(init_latent),
        "cond.source": f32(cond_s),
        "cond.edited": f32(cond_e),
        "mask.patches": i64(torch.from_numpy(
            [v for n, v, c in seed_rec.events if n == "token_mask"][-1].astype(numpy.int64))),
        "seeding.layer_kl": torch.tensor(layer_kl, dtype=torch.float64).float(),
        "seeding.layers": torch.tensor(layers, dtype=torch.int64),
        "seeding.block_score": f32(torch.stack(block_score)),
        "seeding.score": f32(final_seed["token_selected_freq"]),
        "seeding.threshold": f32(final_seed["threshold"].reshape(1)),
        "seeding.tokens": i64(selected),
        "gating.score": f32(tokens_freq),
        "gating.threshold": f32(final_gate["threshold"].reshape(1)),
        "gating.tokens": i64(spatial),
        "edit.tokens": i64(unspatial + spatial_tokens * case["duplicate"]),
        "edit.fixed": i64([len(fix)]),
        "pruning.layer_kl": torch.tensor(prune_kl, dtype=torch.float64).float(),
        "pruning.layers": i64(prune_layers.events[-1][1]),
        "pruning.seed_score": f32(seed_score),
        "pruning.seed_tokens": i64(seed_tokens),
        "pruning.conflict_score": f32(conflict_score),
        "pruning.conflict": i64(conflict),
        "pruning.condition_score": f32(cond_score),
        "pruning.condition": i64(cond_tokens),
        "pruning.removed": i64(removed[-1] if removed else []),
        "final.latents": f32(edited_latent),
        "sdf.points": f32(grid[0]),
        "sdf.values": f32(sdf[0, :, 0]),
    }
    for i in range(len(history) - 1):  # history[i + 1] = the latents after step i's paste
        rec[f"repaint.step{i}"] = f32(history[i + 1])
    rec[f"repaint.step{len(history) - 1}"] = f32(edited_latent)
    # The encoder's query rows (the FPS choice, in token order).
    rec["enc.query_xyz"] = f32(enc_rec.events[-1][1][0, :, :3])
    return rec, draws.recorded


# ------------------------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vecset-edit", required=True, help="checkout of BlueDyee/VecSet-Edit")
    ap.add_argument("--diffusers", required=True, help="folder holding diffusers v0.32.2")
    ap.add_argument("--hub", required=True, help="folder holding huggingface_hub v0.27.1")
    ap.add_argument("--dinov2", required=True, help="checkout of facebookresearch/dinov2")
    ap.add_argument("--out", default=os.path.join(REPO, "tests", "data", "golden", "vecset_edit"))
    ap.add_argument("--cases", default="", help="comma-separated case names (default: all)")
    ap.add_argument("--quick", action="store_true", help="float32 run only, no files written")
    paths = ap.parse_args()
    paths.vecset_edit = os.path.abspath(paths.vecset_edit)
    install_environment(paths)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(1)
    os.makedirs(paths.out, exist_ok=True)
    models = build_models(paths.out)
    floors, summary = {}, {}
    wanted = [c for c in CASES if not paths.cases or c["name"] in paths.cases.split(",")]
    for case in wanted:
        folder = os.path.join(paths.out, case["name"])
        inputs = write_inputs(case, folder)
        rec, recorded = run_case(case, inputs, folder, models, torch.float32)
        if paths.quick:
            print(case["name"], "seeds", rec["seeding.tokens"].numel(), "editable",
                  rec["gating.tokens"].numel(), "removed", rec["pruning.removed"].numel(),
                  "mask", int(rec["mask.patches"].sum()))
            continue
        ref64, _ = run_case(case, inputs, folder, models, torch.float64, replay=recorded)
        floor = {}
        for k, v in rec.items():
            w = ref64.get(k)
            if v.dtype == torch.int64:
                same = w is not None and torch.equal(v, w)
                floor[k] = "equal" if same else "DIFFERENT"
            elif w is None or w.shape != v.shape:
                floor[k] = "shape differs"
            else:
                floor[k] = float((v.double() - w.double()).abs().max()) if v.numel() else 0.0
        floors[case["name"]] = floor
        names = ["seeding_noise", "gating_noise", "edit_noise"]
        tensors = dict(inputs)
        tensors.update(rec)
        for n, t in zip(names, recorded[1:]):
            tensors[f"draw.{n}"] = t
        meta = {"case": json.dumps({k: case[k] for k in ("strength", "duplicate", "elevation")}),
                "pins": json.dumps(PINS)}
        write_safetensors(os.path.join(folder, "reference.safetensors"), tensors, meta)
        n_steps = sum(1 for k in rec if k.startswith("repaint.step"))
        summary[case["name"]] = {
            "seeds": int(rec["seeding.tokens"].numel()),
            "editable": int(rec["gating.tokens"].numel()),
            "edit_tokens": int(rec["edit.tokens"].numel()),
            "removed": int(rec["pruning.removed"].numel()),
            "final_tokens": int(rec["final.latents"].shape[1]),
            "steps": n_steps,
        }
        print(case["name"], json.dumps(summary[case["name"]]))
        bad = [k for k, v in floor.items() if isinstance(v, str) and v != "equal"]
        if bad:
            print("  fp64 run disagrees on", bad)
    with open(os.path.join(paths.out, "reference_error_floor.json"), "w") as f:
        json.dump(floors, f, indent=1, sort_keys=True)
        f.write("\n")
    with open(os.path.join(paths.out, "cases.json"), "w") as f:
        json.dump({"pins": PINS, "cases": CASES, "summary": summary, "tokens": TOKENS,
                   "surface_points": SURFACE_POINTS, "view": VIEW}, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
