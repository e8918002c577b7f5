#!/usr/bin/env python3
"""Writes the JPEG reference data in tests/data/golden/jpeg/ with Pillow.

TripoSG's reference pipeline opens its images with Pillow, which decodes JPEG with libjpeg-turbo.
The script saves three small JPEGs (RGB baseline 4:2:0 at quality 90, RGB progressive at quality
75, grey at quality 85) and, for each, the pixels Pillow decodes from it (8-bit, row-major,
interleaved, no header), with their sizes and Pillow's version in manifest.json.
`ParityImage.JpegsDecodeToPillowsPixels` (tests/core/image_test.cpp) compares vecset's decoder.

    /usr/bin/python3 scripts/golden/jpeg_reference.py [--out DIR]

Needs Debian's python3-pil and python3-numpy.
"""

import argparse
import json
import os

import numpy as np
import PIL
from PIL import Image


def main():
    parser = argparse.ArgumentParser()
    here = os.path.dirname(os.path.abspath(__file__))
    parser.add_argument("--out", default=os.path.join(here, "..", "..", "tests", "data", "golden", "jpeg"))
    out = parser.parse_args().out
    os.makedirs(out, exist_ok=True)
    rng = np.random.default_rng(7)
    y, x = np.mgrid[0:48, 0:64]
    smooth = np.stack([128 + 100 * np.sin(x / 7.0 + y / 9.0),
                       128 + 90 * np.cos(x / 5.0 - y / 11.0),
                       (x * y * 3) % 256], -1)
    pixels = (smooth + rng.normal(0, 8, smooth.shape)).clip(0, 255).astype(np.uint8)
    cases = {
        "rgb_baseline_q90": (pixels, dict(quality=90)),
        "rgb_progressive_q75": (pixels, dict(quality=75, progressive=True)),
        "grey_q85": (pixels[..., 0], dict(quality=85)),
    }
    manifest = {"pillow": PIL.__version__, "cases": {}}
    for name, (image, options) in cases.items():
        path = os.path.join(out, name + ".jpg")
        Image.fromarray(image).save(path, **options)
        decoded = np.asarray(Image.open(path)).astype(np.uint8)
        decoded.tofile(os.path.join(out, name + ".pillow.u8"))
        channels = 1 if decoded.ndim == 2 else decoded.shape[2]
        manifest["cases"][name] = {"width": int(decoded.shape[1]), "height": int(decoded.shape[0]),
                                   "channels": int(channels), "saved_with": options}
    with open(os.path.join(out, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=2)
        f.write("\n")


if __name__ == "__main__":
    main()
