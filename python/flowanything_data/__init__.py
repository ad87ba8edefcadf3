"""Read datasets made by `flowanything generate` in Python: all three layouts (samples, flat,
webdataset tars read in place) through their manifest.jsonl. numpy and Pillow only; the PyTorch
dataset is in flowanything_data.torch (imported on demand).

    import flowanything_data
    ds = flowanything_data.open_dataset("out/set")
    s = ds.read(0)   # {"id", "record", "img1", "img2", "flow", "valid", "occ", "hole"}

img1, img2: HxWx3 uint8 RGB; flow: HxWx2 float32 (u, v) in pixels; valid, occ, hole: HxW bool
(valid.png, occ.png, hole.png as written: valid = the flow is exact there). docs/pytorch.md.
"""
import io
import json
import os
import struct
import tarfile
import zlib

import numpy as np
from PIL import Image

__all__ = ["open_dataset", "Dataset", "read_flo", "read_kitti_flow"]

_FLO_TAG = 202021.25


def read_flo(data, what="flow"):
    """Middlebury .flo bytes -> HxWx2 float32."""
    if len(data) < 12 or struct.unpack("<f", data[:4])[0] != _FLO_TAG:
        raise ValueError(f"{what}: not a .flo file (bad tag)")
    w, h = struct.unpack("<ii", data[4:12])
    if w < 1 or h < 1 or len(data) < 12 + 8 * w * h:
        raise ValueError(f"{what}: truncated .flo ({w}x{h})")
    return np.frombuffer(data, "<f4", count=2 * w * h, offset=12).reshape(h, w, 2).copy()


def _png_16bit_rgb(data, what):
    """A non-interlaced 16-bit RGB PNG (KITTI flow) -> HxWx3 uint16. Pillow reads these as 8-bit."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{what}: not a PNG")
    pos, idat, w = 8, [], None
    while pos + 8 <= len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            if depth != 16 or colour != 2 or interlace:
                raise ValueError(f"{what}: not a 16-bit RGB PNG (KITTI flow)")
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
        pos += 12 + n
    if w is None:
        raise ValueError(f"{what}: PNG without a header")
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), np.uint8)
    bpp, stride = 6, w * 6
    if raw.size != h * (stride + 1):
        raise ValueError(f"{what}: truncated PNG")
    rows = raw.reshape(h, stride + 1)
    out = np.zeros((h, stride), np.uint8)
    prev = np.zeros(stride, np.int32)
    for y in range(h):
        f, line = rows[y, 0], rows[y, 1:].astype(np.int32)
        if f == 0:
            cur = line
        elif f == 2:  # Up
            cur = (line + prev) & 255
        else:  # Sub, Average, Paeth: left to right
            cur = line.copy()
            for x in range(stride):
                a = cur[x - bpp] if x >= bpp else 0
                b = prev[x]
                if f == 1:
                    p = a
                elif f == 3:
                    p = (a + b) >> 1
                elif f == 4:
                    c = prev[x - bpp] if x >= bpp else 0
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                else:
                    raise ValueError(f"{what}: bad PNG filter {f}")
                cur[x] = (cur[x] + p) & 255
        out[y] = cur
        prev = cur
    return out.view(">u2").reshape(h, w, 3).astype(np.uint16)


def read_kitti_flow(data, what="flow"):
    """KITTI 16-bit flow PNG bytes -> (HxWx2 float32 flow, HxW bool valid)."""
    rgb = _png_16bit_rgb(data, what).astype(np.float32)
    flow = (rgb[..., :2] - 32768.0) / 64.0
    return flow.astype(np.float32), rgb[..., 2] > 0


def _image(data, what):
    im = Image.open(io.BytesIO(data))
    im.load()
    if im.mode != "RGB":
        im = im.convert("RGB")
    return np.asarray(im, np.uint8).copy()


def _mask(data, what):
    im = Image.open(io.BytesIO(data))
    im.load()
    return np.asarray(im) > 0


class Dataset:
    """The samples of one generated dataset, in manifest order."""

    def __init__(self, root):
        self.root = os.fspath(root)
        manifests = sorted(f for f in os.listdir(self.root) if f.startswith("manifest") and f.endswith(".jsonl"))
        if "manifest.jsonl" in manifests:
            manifests = ["manifest.jsonl"]  # a merged run: the shard manifests are its parts
        if not manifests:
            raise FileNotFoundError(f"{self.root}: no manifest.jsonl (not a dataset made by flowanything generate)")
        self.records = []
        for m in manifests:
            with open(os.path.join(self.root, m), encoding="utf-8") as f:
                lines = [(n, l) for n, l in enumerate(f, 1) if l.strip()]
            for k, (n, line) in enumerate(lines):
                try:
                    self.records.append(json.loads(line))
                except json.JSONDecodeError:
                    if k == len(lines) - 1:  # a last line cut short by a kill: the sample is not done
                        break
                    raise ValueError(f"{m}: line {n} is not JSON")
        self._tars = {}  # tar name -> (TarFile, {member name: TarInfo})

    def __len__(self):
        return len(self.records)

    def _bytes(self, record, role):
        name = record["files"][role]
        shard = record.get("shard")
        if shard:  # webdataset: the member, read in place
            if shard not in self._tars:
                t = tarfile.open(os.path.join(self.root, shard))
                self._tars[shard] = (t, {m.name: m for m in t.getmembers()})
            t, members = self._tars[shard]
            if name not in members:
                raise FileNotFoundError(f"{shard}: no member {name}")
            return t.extractfile(members[name]).read(), f"{shard}:{name}"
        path = os.path.join(self.root, name)
        with open(path, "rb") as f:
            return f.read(), path

    def read(self, i):
        r = self.records[i]
        out = {"id": r["id"], "record": r}
        for role in ("img1", "img2"):
            out[role] = _image(*self._bytes(r, role))
        data, what = self._bytes(r, "flow")
        known = None  # KITTI flow PNGs say per pixel whether the flow is known (the B channel)
        if what.endswith(".flo"):
            out["flow"] = read_flo(data, what)
        else:
            out["flow"], known = read_kitti_flow(data, what)
        for role in ("valid", "occ", "hole"):
            out[role] = _mask(*self._bytes(r, role)) if role in r["files"] else None
        if known is not None:
            out["valid"] = known if out["valid"] is None else out["valid"] & known
        return out


def open_dataset(root):
    """A dataset made by `flowanything generate` (any layout)."""
    return Dataset(root)
