#!/usr/bin/env python3
"""Outputs that cannot be written: a clear error, nothing under the final name, no temporary left,
and the input untouched.

    disk_faults.py VECSET MODEL_DIR

For `vecset render` (a PNG), `vecset roundtrip` (a GLB and its report) and `vecset edit` (a GLB
and its report), each writing into:
1. a folder whose files may not grow past 16 KB (RLIMIT_FSIZE, SIGXFSZ ignored: writes fail with
   "File too large", as on a full disk; any user can do this);
2. a full disk: a 16 KB tmpfs (needs root and mount; skipped with a note where not allowed);
3. a read-only file system: a tmpfs mounted read-only (the same), or, for a user who is not root,
   a folder without write permission.
Each run must exit 1 (runtime error) with a message that names the output and the system's
reason, leave the folder as it was, and leave the input's bytes as they were.
Exit 0 when all holds, 1 otherwise (each failure named).
"""
import hashlib
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile

from checks import fail, failures

def sha(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def limit_files(limit):
    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def mount_tmpfs(path, options):
    """Mounts a tmpfs at `path`; False where this machine does not allow it."""
    if os.geteuid() != 0 or not shutil.which("mount"):
        return False
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", path],
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return r.returncode == 0


def umount(path):
    subprocess.run(["umount", path], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def check_run(name, cmd, folder, inputs, reason, preexec=None):
    before = sorted(os.listdir(folder))
    hashes = {p: sha(p) for p in inputs}
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                       preexec_fn=preexec)
    err = r.stderr.strip().splitlines()
    last = err[-1] if err else ""
    if r.returncode != 1:
        fail("%s: exit %d, expected 1 (runtime error); stderr: %s" % (name, r.returncode, last))
    if folder not in r.stderr or reason not in r.stderr:
        fail("%s: the message does not name the output folder %s and '%s': %s" %
             (name, folder, reason, last))
    after = sorted(os.listdir(folder))
    if after != before:
        fail("%s: the output folder held %s before and %s after" % (name, before, after))
    for p, h in hashes.items():
        if sha(p) != h:
            fail("%s: the input %s changed" % (name, p))
    print("%-44s exit %d: %s" % (name, r.returncode, last[:150]), flush=True)


def main():
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    vecset, model = sys.argv[1], sys.argv[2]
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    demo = os.path.join(repo, "web", "demos", "snowman.glb")
    tmp = tempfile.mkdtemp(prefix="vecset_disk_")
    mounted = []
    try:
        base = [vecset, "--threads", "1"]
        view = os.path.join(tmp, "view.png")
        subprocess.run(base + ["render", "--mesh", demo, "-o", view, "--size", "128",
                               "--elevation", "0", "--distance", "2.2", "--ortho"], check=True,
                       stdout=subprocess.DEVNULL)
        # The edit removes the top fifth of the view (as the web editor's demo does).
        mask = os.path.join(tmp, "mask.png")
        edited = os.path.join(tmp, "edited.png")
        subprocess.run(base + ["render", "--mesh", demo, "-o", mask, "--size", "128", "--pass",
                               "mask", "--elevation", "0", "--distance", "2.2", "--ortho"],
                       check=True, stdout=subprocess.DEVNULL)
        shutil.copy(view, edited)

        def commands(out):
            return [
                ("render", base + ["render", "--mesh", demo, "-o", os.path.join(out, "v.png"),
                                   "--size", "1024"], [demo]),
                ("roundtrip", base + ["roundtrip", "--model", model, "--mesh", demo, "-o",
                                      os.path.join(out, "rt.glb"), "--report",
                                      os.path.join(out, "rt.json"), "--resolution", "32",
                                      "--surface-points", "4096"], [demo]),
                ("edit", base + ["edit", "--model", model, "--mesh", demo, "--source-view", view,
                                 "--edited-view", edited, "--mask", mask, "--elevation", "0",
                                 "--distance", "2.2", "--ortho", "--resolution", "32",
                                 "--surface-points", "4096", "--steps", "2", "-o",
                                 os.path.join(out, "e.glb"), "--report",
                                 os.path.join(out, "e.json")], [demo, view, edited, mask]),
            ]

        # 1. A file-size limit (any user).
        out = os.path.join(tmp, "limited")
        os.makedirs(out)
        for name, cmd, inputs in commands(out):
            check_run("%s, files limited to 16 KB" % name, cmd, out, inputs, "File too large",
                      preexec=limit_files(16 << 10))

        # 2. A full disk.
        full = os.path.join(tmp, "full")
        os.makedirs(full)
        if mount_tmpfs(full, "size=16k"):
            mounted.append(full)
            for name, cmd, inputs in commands(full):
                check_run("%s, 16 KB disk" % name, cmd, full, inputs, "No space left on device")
        else:
            print("a full disk: skipped (mounting a tmpfs needs root and mount here)")

        # 3. A read-only file system, or a folder without write permission.
        ro = os.path.join(tmp, "readonly")
        os.makedirs(ro)
        if mount_tmpfs(ro, "ro,size=16k"):
            mounted.append(ro)
            reason = "Read-only file system"
        elif os.geteuid() != 0:
            os.chmod(ro, 0o555)
            reason = "Permission denied"
        else:
            reason = None
            print("a read-only folder: skipped (root ignores permissions and cannot mount here)")
        if reason:
            for name, cmd, inputs in commands(ro):
                check_run("%s, %s" % (name, reason.lower()), cmd, ro, inputs, reason)
    finally:
        for m in mounted:
            umount(m)
        shutil.rmtree(tmp, ignore_errors=True)
    if failures:
        print("%d failure(s)" % len(failures))
        return 1
    print("ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
