"""What the fault tests (kill_resume.py, disk_faults.py, serve_faults.py) share: the list of
failures each reports at its end, and whether a file written by vecset is complete, from its
bytes alone (vecset is killed while it writes and must never leave a file cut short under its
final name)."""
import json
import struct

failures = []


def fail(what):
    """Records a failure (the script exits 1 at its end) and prints it at once."""
    failures.append(what)
    print("FAIL:", what, flush=True)



def cut_short(name, data):
    """None when `data` (the bytes of a file named `name`) is complete, else what is wrong."""
    if name.endswith(".json"):
        try:
            json.loads(data.decode("utf-8"))
        except (ValueError, UnicodeDecodeError) as e:
            return "not JSON (%s)" % e
    elif name.endswith(".glb"):
        if len(data) < 12 or data[:4] != b"glTF":
            return "no GLB header"
        declared = struct.unpack("<I", data[8:12])[0]
        if declared != len(data):
            return "GLB length field %d, file %d bytes" % (declared, len(data))
    elif name.endswith(".safetensors"):
        if len(data) < 8:
            return "shorter than a safetensors header"
        n = struct.unpack("<Q", data[:8])[0]
        if 8 + n > len(data):
            return "header of %d bytes in a file of %d" % (n, len(data))
        try:
            header = json.loads(data[8:8 + n].decode("utf-8"))
        except (ValueError, UnicodeDecodeError) as e:
            return "header not JSON (%s)" % e
        end = max([v["data_offsets"][1] for k, v in header.items() if k != "__metadata__"] + [0])
        if 8 + n + end != len(data):
            return "data ends at %d, file %d bytes" % (8 + n + end, len(data))
    elif name.endswith(".png"):
        if not data.startswith(b"\x89PNG") or not data.endswith(b"IEND\xaeB`\x82"):
            return "PNG without its IEND chunk"
    return None
