#!/usr/bin/python3
"""Trains the official RAFT code for a few steps on a dataset made by `flowanything generate`,
through flowanything_data.torch (docs/pytorch.md). The official code stays outside this repository:

  PYTHONPATH=python /usr/bin/python3 python/examples/train_official_raft.py \
      --raft ../shared/ref/RAFT --data out/set --steps 5

It uses RAFT's own model (core/raft.py) with its train.py settings (AdamW, OneCycle, sequence loss
with gamma 0.8, clip 1.0); random crops are a plain numpy augment here, not RAFT's FlowAugmentor."""
import argparse
import sys

import numpy as np
import torch

import flowanything_data.torch as fa_torch


def sequence_loss(preds, flow, valid, gamma=0.8, max_flow=400):
    """RAFT's train.py loss: weighted L1 over the iterations, valid pixels with |flow| < max_flow."""
    mag = torch.sum(flow ** 2, dim=1).sqrt()
    valid = (valid >= 0.5) & (mag < max_flow)
    loss = 0.0
    for i, p in enumerate(preds):
        w = gamma ** (len(preds) - i - 1)
        loss = loss + w * (valid[:, None] * (p - flow).abs()).mean()
    return loss


def random_crop(h, w, seed):
    rng = np.random.default_rng(seed)

    def crop(img1, img2, flow, valid):
        y = rng.integers(0, img1.shape[0] - h + 1)
        x = rng.integers(0, img1.shape[1] - w + 1)
        s = np.s_[y:y + h, x:x + w]
        return img1[s], img2[s], flow[s], valid[s]
    return crop


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--raft", required=True, help="the official RAFT repository (its core/ is imported)")
    ap.add_argument("--data", required=True, help="a dataset made by flowanything generate")
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--crop", type=int, nargs=2, default=[256, 320])
    ap.add_argument("--small", action="store_true")
    a = ap.parse_args()
    sys.path.insert(0, a.raft + "/core")
    try:
        import scipy  # noqa: F401 (RAFT's utils import it for forward_interpolate, used only at evaluation)
    except ImportError:
        import types
        sys.modules["scipy"] = types.SimpleNamespace(interpolate=None)
    from raft import RAFT  # noqa: E402 (the official model)

    args = argparse.Namespace(small=a.small, mixed_precision=False, alternate_corr=False, dropout=0.0)
    torch.manual_seed(1)
    model = RAFT(args)
    model.train()
    ds = fa_torch.FlowAnythingDataset(a.data, augment=random_crop(a.crop[0], a.crop[1], 1))
    loader = torch.utils.data.DataLoader(ds, batch_size=a.batch, shuffle=True, drop_last=True,
                                         generator=torch.Generator().manual_seed(1))
    opt = torch.optim.AdamW(model.parameters(), lr=1.25e-4, weight_decay=1e-4, eps=1e-8)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, 1.25e-4, a.steps + 100, pct_start=0.05,
                                                cycle_momentum=False, anneal_strategy="linear")
    step = 0
    while step < a.steps:
        for img1, img2, flow, valid in loader:
            opt.zero_grad()
            loss = sequence_loss(model(img1, img2, iters=12), flow, valid)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            opt.step()
            sched.step()
            step += 1
            print(f"step {step} loss {loss.item():.4f}", flush=True)
            if step == a.steps:
                break


if __name__ == "__main__":
    main()
