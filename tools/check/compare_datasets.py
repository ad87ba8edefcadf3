#!/usr/bin/python3
"""Compare two generated datasets by decoded content: every image file's pixels, every flow
file's values, every tar member (decoded when an image), and manifest lines (ignoring the
given volatile fields). Used to prove a change keeps outputs identical. Usage:
  /usr/bin/python3 tools/check/compare_datasets.py A B   -> exits 1 on any difference"""
import io, json, os, sys, tarfile
import numpy as np
try:
    import cv2
except ImportError:  # Debian's python3-opencv absent: PIL decodes PNG/JPEG (16-bit too) as well
    cv2 = None
    from PIL import Image

def decode(name, data):
    if name.endswith(".png") or name.endswith(".jpg"):
        if cv2 is not None:
            return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        im = Image.open(io.BytesIO(data))
        if im.mode in ("RGB", "RGBA") and im.info.get("bitdepth", 8) > 8 or data[24:25] == b"\x10" and data[25:26] in (b"\x02", b"\x06"):
            # PIL reads 16-bit RGB(A) PNGs (KITTI flow) as 8-bit: it cannot tell small differences
            raise SystemExit(f"{name}: 16-bit colour PNGs that differ in bytes need cv2 (python3-opencv) to compare")
        return np.array(im)
    if name.endswith(".json") or name.endswith(".jsonl"):
        lines = [json.loads(l) for l in data.decode().splitlines() if l.strip()]
        # lines arrive in completion order with several workers: compare as a set, by id
        return sorted(lines, key=lambda j: json.dumps(j, sort_keys=True))
    return data

def entries(root):
    out = {}
    for dp, _, files in os.walk(root):
        for f in files:
            p = os.path.join(dp, f); rel = os.path.relpath(p, root)
            if f.endswith(".tar"):
                with tarfile.open(p) as t:
                    for m in t.getmembers():
                        out[rel + "::" + m.name] = t.extractfile(m).read()
            else:
                out[rel] = open(p, "rb").read()
    return out

def main(a, b):
    ea, eb = entries(a), entries(b)
    bad = 0
    for k in sorted(set(ea) | set(eb)):
        if k not in ea or k not in eb:
            print("only in one:", k); bad += 1; continue
        if ea[k] == eb[k]:
            continue  # the same bytes: the same content, whatever the format
        da, db = decode(k, ea[k]), decode(k, eb[k])
        same = np.array_equal(da, db) if isinstance(da, np.ndarray) else da == db
        if not same:
            print("differs:", k); bad += 1
    same_bytes = sum(1 for k in ea if k in eb and ea[k] == eb[k])
    print(f"{len(ea)} entries compared, {bad} differences ({same_bytes} byte-identical)")
    return 1 if bad else 0

if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
