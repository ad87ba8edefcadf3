#!/usr/bin/python3
"""What the fill mask misses: the revealed pixels of `flowanything realism --sequence SEQ --save DIR`
that our mask leaves unmarked, and what the generator rendered there (docs/realism.md).

  /usr/bin/python3 tools/check/realism_misses.py SEQ DIR [METHOD]   (METHOD: default mpi+smooth)

For each pair folder FROM-TO of DIR it reads regions.png, METHOD-reasons.png and METHOD-depth.png
(our rendered depth, mm) and, from SEQ, both frames' depth, the poses and the intrinsics. For every
revealed pixel the mask misses it compares the rendered depth with the second frame's true depth,
maps the rendered content back into the first camera (x_s) and compares x_s with the true source
position x_1 of the point the second frame sees there. Needs numpy and PIL (Debian's python3).
"""
import os
import sys

import numpy as np
from PIL import Image

REVEALED_RGB = (255, 200, 0)  # regions.png is written by OpenCV as BGR (0, 200, 255)


def depth_m(path):
    z = np.array(Image.open(path)).astype(np.float64) / 1000.0
    z[(z <= 0) | (z >= 65.535)] = 0
    return z


def main():
    seq, root = sys.argv[1], sys.argv[2]
    method = sys.argv[3] if len(sys.argv) > 3 else "mpi+smooth"
    k = np.loadtxt(os.path.join(seq, "camera-intrinsics.txt"))
    k_inv = np.linalg.inv(k)
    missed = nearer = farther = consistent = 0
    offsets = []
    pairs = [p for p in sorted(os.listdir(root)) if p.count("-") == 1 and p.replace("-", "").isdigit()]
    for pair in pairs:
        a, b = (int(v) for v in pair.split("-"))
        frame = lambda i, what: os.path.join(seq, "frame-%06d.%s" % (i, what))
        z1, z2 = depth_m(frame(a, "depth.png")), depth_m(frame(b, "depth.png"))
        d = os.path.join(root, pair)
        regions = np.array(Image.open(os.path.join(d, "regions.png")).convert("RGB"))
        reasons = np.array(Image.open(os.path.join(d, method + "-reasons.png")))
        rendered = depth_m(os.path.join(d, method + "-depth.png"))
        m = np.linalg.inv(np.loadtxt(frame(b, "pose.txt"))) @ np.loadtxt(frame(a, "pose.txt"))
        r, t = m[:3, :3], m[:3, 3]
        ys, xs = np.nonzero(np.all(regions == REVEALED_RGB, axis=2) & (reasons == 0) & (rendered > 0))
        missed += len(ys)
        rays = np.stack([xs, ys, np.ones_like(xs)], 1).astype(np.float64) @ k_inv.T

        def to_source(z):  # X_1 = R^T (z K^-1 x - t), projected
            p = ((rays * z[:, None] - t) @ r) @ k.T
            return p[:, 0] / p[:, 2], p[:, 1] / p[:, 2], p[:, 2]

        zr, zt = rendered[ys, xs], z2[ys, xs]
        nearer += int(np.sum(zr < zt * 0.95))
        farther += int(np.sum(zr > zt * 1.05))
        us, vs, zs = to_source(zr)
        u1, v1, _ = to_source(zt)
        h, w = z1.shape
        ui, vi = np.clip(np.round(us).astype(int), 0, w - 1), np.clip(np.round(vs).astype(int), 0, h - 1)
        consistent += int(np.sum(np.abs(z1[vi, ui] - zs) < 0.03 * zs))
        offsets.extend(np.hypot(us - u1, vs - v1))
    if missed == 0:
        print("no missed revealed pixels")
        return
    share = lambda n: 100.0 * n / missed
    print("missed revealed pixels: %d over %d pairs" % (missed, len(pairs)))
    print("  rendered nearer than the true depth by > 5%%: %.1f %%, farther: %.1f %%" % (share(nearer), share(farther)))
    print("  the first frame's depth at x_s equals the rendered content's (3 %%): %.1f %%" % share(consistent))
    print("  |x_s - x_1|: median %.2f px, 90th percentile %.2f px" % (np.median(offsets), np.percentile(offsets, 90)))


if __name__ == "__main__":
    main()
