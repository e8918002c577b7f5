#!/usr/bin/env python3
"""Writes the DINOv2 reference data in tests/data/golden/dinov2/ from the authors' implementation.

The outputs come from `DinoVisionTransformer` of facebookresearch/dinov2 (the code that trained
the DINOv2 weights), run unmodified on CPU in float32, at a small random config. The weights are
saved under the Hugging Face `Dinov2Model` key names, which is the layout of TripoSG's
image_encoder_dinov2/ and of vecset's loader, so the C++ test loads them with the real loader.

    /usr/bin/python3 scripts/golden/dinov2_reference.py --dinov2 CHECKOUT [--out DIR]

CHECKOUT is a checkout of facebookresearch/dinov2 (the folder that holds the `dinov2` package).
Needs Debian's python3-torch (1.13) and python3-numpy; nothing else.

torch 1.13 has no `F.scaled_dot_product_attention`, which dinov2's `Attention` calls; the script
supplies the textbook formula softmax(q k^T / sqrt(d)) v (no mask, no dropout) under that name.
xFormers is disabled (XFORMERS_DISABLED), so `MemEffAttention` runs that same `Attention`.
"""

import argparse
import json
import math
import os
import struct
import sys

import torch
import torch.nn.functional as F

SEED = 1003
CONFIG = {
    "model_type": "dinov2",
    "hidden_size": 32,
    "num_hidden_layers": 2,
    "num_attention_heads": 4,
    "mlp_ratio": 4,
    "patch_size": 4,
    "image_size": 16,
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

# name, pixel shape [B, 3, H, W], interpolate_offset of dinov2 (0.1: the scale-factor form that
# older transformers releases also use; 0: an explicit output size, as current transformers do)
CASES = [
    ("native", (2, 3, 16, 16), 0.1),  # 4 x 4 patches: the table as it is
    ("up_square", (1, 3, 24, 24), 0.1),  # 6 x 6
    ("up_wide", (1, 3, 20, 28), 0.1),  # 5 x 7
    ("down", (1, 3, 8, 12), 0.1),  # 2 x 3
    ("size_wide", (1, 3, 20, 28), 0.0),  # 5 x 7, interpolate(size=...)
]


def textbook_attention(q, k, v, attn_mask=None, dropout_p=0.0, is_causal=False):
    assert attn_mask is None and dropout_p == 0.0 and not is_causal
    w = torch.softmax((q @ k.transpose(-2, -1)) / math.sqrt(q.shape[-1]), dim=-1)
    return w @ v


def hf_weights(dim, layers, mlp, n_pos, patch, gen):
    """Random weights under the Dinov2Model key names, in sorted key order."""
    shapes = {
        "embeddings.cls_token": (1, 1, dim),
        "embeddings.mask_token": (1, dim),
        "embeddings.position_embeddings": (1, n_pos, dim),
        "embeddings.patch_embeddings.projection.weight": (dim, 3, patch, patch),
        "embeddings.patch_embeddings.projection.bias": (dim,),
        "layernorm.weight": (dim,),
        "layernorm.bias": (dim,),
    }
    for i in range(layers):
        p = f"encoder.layer.{i}."
        for n in ("query", "key", "value"):
            shapes[p + f"attention.attention.{n}.weight"] = (dim, dim)
            shapes[p + f"attention.attention.{n}.bias"] = (dim,)
        shapes[p + "attention.output.dense.weight"] = (dim, dim)
        shapes[p + "attention.output.dense.bias"] = (dim,)
        for n in ("norm1", "norm2"):
            shapes[p + f"{n}.weight"] = (dim,)
            shapes[p + f"{n}.bias"] = (dim,)
        shapes[p + "layer_scale1.lambda1"] = (dim,)
        shapes[p + "layer_scale2.lambda1"] = (dim,)
        shapes[p + "mlp.fc1.weight"] = (mlp, dim)
        shapes[p + "mlp.fc1.bias"] = (mlp,)
        shapes[p + "mlp.fc2.weight"] = (dim, mlp)
        shapes[p + "mlp.fc2.bias"] = (dim,)
    out = {}
    for key in sorted(shapes):
        s = shapes[key]
        z = torch.randn(s, generator=gen, dtype=torch.float64)
        if key.endswith("lambda1"):
            t = 0.5 + 0.2 * z  # trained layer scales are far from their 1e-5 start
        elif "norm" in key and key.endswith(".weight"):
            t = 1.0 + 0.1 * z  # not 1, so a missing or swapped affine shows
        elif key.endswith(".bias"):
            t = 0.05 * z
        elif key.endswith("projection.weight"):
            t = z / math.sqrt(3 * patch * patch)
        elif key.endswith(".weight"):
            t = z / math.sqrt(s[1])
            if ".query." in key or ".key." in key:
                t = 1.7 * t  # sharper attention than a uniform one
        elif key.endswith("position_embeddings"):
            t = 0.5 * z
        else:  # cls_token, mask_token
            t = z
        out[key] = t.float()
    return out


def to_dinov2(hf, layers):
    """The same weights under dinov2's own names (fused qkv, blocks.{i}, ls*.gamma)."""
    m = {
        "cls_token": hf["embeddings.cls_token"],
        "mask_token": hf["embeddings.mask_token"],
        "pos_embed": hf["embeddings.position_embeddings"],
        "patch_embed.proj.weight": hf["embeddings.patch_embeddings.projection.weight"],
        "patch_embed.proj.bias": hf["embeddings.patch_embeddings.projection.bias"],
        "norm.weight": hf["layernorm.weight"],
        "norm.bias": hf["layernorm.bias"],
    }
    for i in range(layers):
        p, q = f"encoder.layer.{i}.", f"blocks.{i}."
        a = p + "attention.attention."
        for s in ("weight", "bias"):
            m[q + f"attn.qkv.{s}"] = torch.cat([hf[a + f"{n}.{s}"] for n in ("query", "key", "value")])
            m[q + f"attn.proj.{s}"] = hf[p + f"attention.output.dense.{s}"]
            for n in ("norm1", "norm2"):
                m[q + f"{n}.{s}"] = hf[p + f"{n}.{s}"]
            for n in ("fc1", "fc2"):
                m[q + f"mlp.{n}.{s}"] = hf[p + f"mlp.{n}.{s}"]
        m[q + "ls1.gamma"] = hf[p + "layer_scale1.lambda1"]
        m[q + "ls2.gamma"] = hf[p + "layer_scale2.lambda1"]
    return m


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from safetensors_io import write_safetensors  # noqa: E402


def build(vits, offset, weights, dtype):
    c = CONFIG
    model = vits.DinoVisionTransformer(
        img_size=c["image_size"], patch_size=c["patch_size"], embed_dim=c["hidden_size"],
        depth=c["num_hidden_layers"], num_heads=c["num_attention_heads"], mlp_ratio=c["mlp_ratio"],
        qkv_bias=c["qkv_bias"], init_values=c["layerscale_value"], block_chunks=0,
        interpolate_offset=offset, interpolate_antialias=False)
    model.load_state_dict(weights, strict=True)  # raises on any missing or unexpected key
    return model.to(dtype).eval()


def run(model, x):
    """Embeddings, every block's output and the final LayerNorm over all tokens."""
    out = {}
    with torch.no_grad():
        h = model.prepare_tokens_with_masks(x)
        out["embeddings"] = h
        for i, blk in enumerate(model.blocks):
            h = blk(h)
            out[f"layer.{i}"] = h
        out["last_hidden_state"] = model.norm(h)
        f = model.forward_features(x)
        whole = torch.cat([f["x_norm_clstoken"].unsqueeze(1), f["x_norm_patchtokens"]], dim=1)
        assert torch.equal(whole, out["last_hidden_state"]), "forward_features disagrees"
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dinov2", required=True, help="checkout of facebookresearch/dinov2")
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--out", default=os.path.join(here, "..", "..", "tests/data/golden/dinov2"))
    a = ap.parse_args()
    os.environ["XFORMERS_DISABLED"] = "1"
    F.scaled_dot_product_attention = textbook_attention
    sys.path.insert(0, a.dinov2)
    from dinov2.models import vision_transformer as vits

    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(1)
    gen = torch.Generator().manual_seed(SEED)
    c = CONFIG
    n = c["image_size"] // c["patch_size"]
    hf = hf_weights(c["hidden_size"], c["num_hidden_layers"], c["hidden_size"] * c["mlp_ratio"],
                    1 + n * n, c["patch_size"], gen)
    fb = to_dinov2(hf, c["num_hidden_layers"])

    cases, floor = {}, {}
    for name, shape, offset in CASES:
        x = torch.randn(shape, generator=gen, dtype=torch.float64).float()
        cases[f"{name}.pixel_values"] = x
        got = run(build(vits, offset, fb, torch.float32), x)
        ref64 = run(build(vits, offset, {k: v.double() for k, v in fb.items()}, torch.float64),
                    x.double())
        for k, v in got.items():
            cases[f"{name}.{k}"] = v
            floor[f"{name}.{k}"] = float((v.double() - ref64[k]).abs().max())
        print(f"{name:10s} {list(shape)} -> {list(got['last_hidden_state'].shape)}"
              f"  fp32 vs fp64 max {floor[f'{name}.last_hidden_state']:.2e}")

    os.makedirs(a.out, exist_ok=True)
    meta = {name: json.dumps({"interpolate_offset": off}) for name, _, off in CASES}
    write_safetensors(os.path.join(a.out, "model.safetensors"), hf)
    write_safetensors(os.path.join(a.out, "cases.safetensors"), cases, meta)
    with open(os.path.join(a.out, "config.json"), "w") as f:
        json.dump(c, f, indent=2)
        f.write("\n")
    with open(os.path.join(a.out, "reference_error_floor.json"), "w") as f:
        json.dump(floor, f, indent=2, sort_keys=True)
        f.write("\n")


if __name__ == "__main__":
    main()
