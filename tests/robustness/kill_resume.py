#!/usr/bin/env python3
"""Killed at random points, vecset never leaves a truncated file under a final name, and a
resumable command continues to the result an uninterrupted run gives.

    kill_resume.py VECSET MODEL_DIR [--kills N] [--seed S]

1. `vecset bench run` on two small toy cases, uninterrupted: the reference summary.
2. The same command in a fresh work folder, killed with SIGKILL at a random moment of its run
   (seeded), again and again; after every kill each file under its final name must be whole
   (JSON parses, a GLB's length field equals its size, a PNG ends with IEND). Then it is run to
   the end, and its summary must equal the reference's (the seconds and memory aside).
3. `vecset edit` killed the same way: the output mesh and the report are either absent or whole,
   and the input is untouched.
4. `vecset train vae` (a tiny VAE, checkpoints every 5 updates) killed the same way and resumed
   with --resume each time: every checkpoint and export is whole (a safetensors file's header
   and data add up to its size), and the run resumed to the end exports the uninterrupted run's
   weights bit for bit.

Temporaries (`NAME.tmp-PID-N`, which a killed writer leaves behind) are allowed; they are never
read as results. Exit 0 when all holds, 1 otherwise (each failure named).
"""
import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from checks import cut_short, fail, failures

def whole(path):
    """None when the file under this final name is complete, else what is wrong with it."""
    with open(path, "rb") as f:
        return cut_short(os.path.basename(path), f.read())


def check_folder(folder, when):
    for root, _, files in os.walk(folder):
        for f in files:
            if ".tmp-" in f:
                continue
            p = os.path.join(root, f)
            problem = whole(p)
            if problem:
                fail("%s: %s is cut short: %s" % (when, os.path.relpath(p, folder), problem))


def run_and_kill(cmd, after):
    """Starts cmd, kills it with SIGKILL after `after` seconds; returns its exit code (None when
    killed)."""
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True)
    try:
        return p.wait(timeout=after)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
        return None


def figures(summary):
    """The summary's per-method figures without the run's seconds and memory."""
    out = {}
    for m, row in summary["methods"].items():
        out[m] = {k: v for k, v in row.items() if "seconds" not in k and "rss" not in k}
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("vecset")
    ap.add_argument("model")
    ap.add_argument("--kills", type=int, default=5)
    ap.add_argument("--seed", type=int, default=7)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    tmp = tempfile.mkdtemp(prefix="vecset_kill_")
    try:
        vecset = [a.vecset, "--threads", "1", "--quiet"]
        cases = os.path.join(tmp, "cases")
        subprocess.run(vecset + ["bench", "make-toy", "--count", "2", "--size", "64",
                                 "--resolution", "40", "-o", cases], check=True)
        bench = ["bench", "run", "--cases", cases, "--model", a.model, "--methods",
                 "roundtrip,oracle-box", "--resolution", "32", "--surface-points", "4096"]
        t0 = time.monotonic()
        subprocess.run(vecset + bench + ["--json", os.path.join(tmp, "ref.json")], check=True,
                       stdout=subprocess.DEVNULL)
        duration = time.monotonic() - t0
        with open(os.path.join(tmp, "ref.json")) as f:
            reference = json.load(f)

        out = os.path.join(tmp, "run.json")
        killed = 0
        for k in range(a.kills):
            after = rng.uniform(0.03, 0.4) * duration
            rc = run_and_kill(vecset + bench + ["--json", out], after)
            if rc is None:
                killed += 1
            elif rc != 0:
                fail("bench run exited %d after a kill" % rc)
            check_folder(tmp, "bench run killed after %.1f s" % after)
        rc = subprocess.run(vecset + bench + ["--json", out], stdout=subprocess.DEVNULL).returncode
        if rc != 0:
            fail("the resumed bench run exited %d" % rc)
        check_folder(tmp, "the resumed bench run")
        with open(out) as f:
            resumed = json.load(f)
        if figures(resumed) != figures(reference):
            fail("the resumed run's figures differ from the uninterrupted run's:\n%s\n%s" %
                 (json.dumps(figures(resumed), sort_keys=True),
                  json.dumps(figures(reference), sort_keys=True)))
        print("bench run: %d of %d runs killed (reference %.1f s), resumed to the same figures" %
              (killed, a.kills, duration), flush=True)

        # vecset edit on the first case: outputs absent or whole, the input untouched.
        case = os.path.join(cases, sorted(d for d in os.listdir(cases)
                                          if os.path.isdir(os.path.join(cases, d)))[0])
        with open(os.path.join(case, "case.json")) as f:
            cam = json.load(f)["camera"]
        src = os.path.join(case, "source.glb")
        with open(src, "rb") as f:
            src_bytes = f.read()
        edit_dir = os.path.join(tmp, "edit")
        os.makedirs(edit_dir)
        edit = ["edit", "--model", a.model, "--mesh", src, "--source-view",
                os.path.join(case, "source_view.png"), "--edited-view",
                os.path.join(case, "edited_view.png"), "--mask", os.path.join(case, "mask.png"),
                "--azimuth", str(cam["azimuth_deg"]), "--elevation", str(cam["elevation_deg"]),
                "--distance", str(cam["distance"]), "--ortho", "--ortho-half",
                str(cam["ortho_half"]), "--frame", "bench", "--mask-threshold", "0.25",
                "--resolution", "32", "--surface-points", "4096", "-o",
                os.path.join(edit_dir, "edit.glb"), "--report",
                os.path.join(edit_dir, "report.json")]
        t0 = time.monotonic()
        rc = subprocess.run(vecset + edit, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL).returncode
        edit_duration = time.monotonic() - t0
        if rc != 0:
            fail("vecset edit of %s exited %d" % (case, rc))
        for k in range(a.kills):
            shutil.rmtree(edit_dir)
            os.makedirs(edit_dir)
            after = rng.uniform(0.3, 1.0) * edit_duration
            run_and_kill(vecset + edit, after)
            check_folder(edit_dir, "vecset edit killed after %.1f s" % after)
        with open(src, "rb") as f:
            if f.read() != src_bytes:
                fail("the edit's input mesh changed")
        print("vecset edit: %d kills within its %.1f s, no output cut short" %
              (a.kills, edit_duration), flush=True)

        # vecset train vae: killed and resumed; the export equals the uninterrupted run's.
        train = ["train", "vae", "--shapes", "8", "--batch", "2", "--steps", "80",
                 "--checkpoint-every", "5", "--log-every", "5", "--latent-channels", "4",
                 "--heads", "2", "--width-encoder", "16", "--width-decoder", "16",
                 "--encoder-layers", "1", "--decoder-layers", "1", "--tokens", "16",
                 "--surface-points", "256", "--queries", "256", "--stats-shapes", "4",
                 "--seed", "3"]
        exported = ["model/vae/diffusion_pytorch_model.safetensors", "model/vae/config.json",
                    "latent_stats.json"]
        ref_run = os.path.join(tmp, "train_ref")
        t0 = time.monotonic()
        subprocess.run(vecset + train + ["-o", ref_run], check=True, stdout=subprocess.DEVNULL)
        train_duration = time.monotonic() - t0
        run = os.path.join(tmp, "train")
        killed = 0
        for k in range(a.kills):
            after = rng.uniform(0.1, 1.0) * train_duration
            rc = run_and_kill(vecset + train + ["-o", run, "--resume"], after)
            if rc is None:
                killed += 1
            elif rc != 0:
                fail("train vae --resume exited %d after a kill" % rc)
            check_folder(run, "train vae killed after %.1f s" % after)
        rc = subprocess.run(vecset + train + ["-o", run, "--resume"],
                            stdout=subprocess.DEVNULL).returncode
        if rc != 0:
            fail("the resumed training exited %d" % rc)
        check_folder(run, "the resumed training")
        for f in exported:
            with open(os.path.join(ref_run, f), "rb") as x, open(os.path.join(run, f), "rb") as y:
                if x.read() != y.read():
                    fail("the resumed training's %s differs from the uninterrupted run's" % f)
        print("train vae: %d of %d runs killed (reference %.1f s), resumed to the same weights" %
              (killed, a.kills, train_duration), flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if failures:
        print("%d failure(s)" % len(failures))
        return 1
    print("ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
