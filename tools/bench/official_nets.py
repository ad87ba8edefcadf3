#!/usr/bin/python3
"""Times the official RAFT or SEA-RAFT PyTorch code from ../shared/ref/ (BSD-3, never copied into
this repository) in-process: ms per pair (eval mode, no grad, test_mode) and s per training step
(train mode, the official loss, AdamW, clipping), on random weights and random inputs, with the
thread count given. One implementation per process: both repositories name their modules alike.

  /usr/bin/python3 tools/bench/official_nets.py --impl raft|sea-raft --ref ../shared/ref \
      --models raft,raft-small | sea-raft-s,sea-raft-m --sizes 368x496,440x1024 --threads 1,2 \
      [--runs 3] [--train-crop 368x496 --train-batch 2 --train-steps 3] [--device cpu|cuda]

Prints one line per measurement in the format of fa_nets_bench / tools/bench/vs_official.sh.
--device cuda (tools/device/cuda_check.sh): model and inputs on the GPU, the clock read after
torch.cuda.synchronize(); PyTorch's default TF32 settings, which are LibTorch's (fa_nets_bench).
Runs with or without torchvision (SEA-RAFT's ImageNet initialisation is skipped either way).
"""
import argparse
import os
import sys
import time
import types


def stub_hub():
    # SEA-RAFT's core/raft.py imports huggingface_hub.PyTorchModelHubMixin (not in Debian).
    hub = types.ModuleType("huggingface_hub")

    class PyTorchModelHubMixin:
        def __init_subclass__(cls, **kwargs):
            super().__init_subclass__()

    hub.PyTorchModelHubMixin = PyTorchModelHubMixin
    sys.modules["huggingface_hub"] = hub


def stub_scipy():
    # utils/utils.py imports scipy.interpolate for forward_interpolate (warm starts), unused here;
    # Debian's python3-scipy may be absent.
    try:
        import scipy.interpolate  # noqa: F401
    except ImportError:
        scipy = types.ModuleType("scipy")
        scipy.interpolate = types.ModuleType("scipy.interpolate")
        sys.modules["scipy"] = scipy
        sys.modules["scipy.interpolate"] = scipy.interpolate


def no_pretrained_resnets():
    # The official ResNet init asks torchvision for ImageNet weights; there is no network here.
    try:
        import torchvision.models as tvm
    except ImportError:
        # No torchvision (a bare PyTorch wheel): ResNetFPN's init then merges an empty dict.
        tv = types.ModuleType("torchvision")
        tvm = types.ModuleType("torchvision.models")

        class _NoWeights:
            def state_dict(self):
                return {}

        for name in ("resnet18", "resnet34"):
            setattr(tvm, name, lambda *a, **k: _NoWeights())
        for name in ("ResNet18_Weights", "ResNet34_Weights"):
            setattr(tvm, name, types.SimpleNamespace(IMAGENET1K_V1=None))
        tv.models = tvm
        sys.modules["torchvision"] = tv
        sys.modules["torchvision.models"] = tvm
        return
    for name in ("resnet18", "resnet34"):
        orig = getattr(tvm, name)
        setattr(tvm, name, lambda *a, _o=orig, **k: _o())


def build(impl, model, ref):
    stub_scipy()
    if impl == "raft":
        sys.path.insert(0, os.path.join(ref, "RAFT", "core"))
        from raft import RAFT
        args = argparse.Namespace(small=(model == "raft-small"), mixed_precision=False, alternate_corr=False,
                                  dropout=0.0)
        net = RAFT(args)
        iters = 12
        return net, iters, lambda out: out
    stub_hub()
    no_pretrained_resnets()
    sys.path.insert(0, os.path.join(ref, "SEA-RAFT", "core"))
    sys.path.insert(0, os.path.join(ref, "SEA-RAFT"))
    from config.parser import json_to_args
    from raft import RAFT
    size = {"sea-raft-s": "S", "sea-raft-m": "M", "sea-raft-l": "L"}[model]
    args = json_to_args(os.path.join(ref, "SEA-RAFT", "config", "eval", "spring-%s.json" % size))
    net = RAFT(args)
    return net, args.iters, lambda out: out


def raft_loss(preds, gt, valid, gamma=0.8, max_flow=400):
    # RAFT train.py sequence_loss (the formula; train.py itself imports cv2 and tensorboard)
    import torch
    mag = torch.sum(gt ** 2, dim=1).sqrt()
    valid = (valid >= 0.5) & (mag < max_flow)
    loss = 0.0
    for i, p in enumerate(preds):
        loss = loss + gamma ** (len(preds) - i - 1) * (valid[:, None] * (p - gt).abs()).mean()
    return loss


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--impl", required=True, choices=["raft", "sea-raft"])
    ap.add_argument("--ref", default=os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "ref"))
    ap.add_argument("--models", required=True)
    ap.add_argument("--sizes", default="368x496,440x1024")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--train-crop", default="")
    ap.add_argument("--train-batch", type=int, default=2)
    ap.add_argument("--train-steps", type=int, default=3)
    ap.add_argument("--device", default="cpu")
    a = ap.parse_args()
    import torch
    dev = torch.device(a.device)

    def sync():
        if dev.type == "cuda":
            torch.cuda.synchronize(dev)

    a.sync = sync
    a.dev = dev
    for model in a.models.split(","):
        torch.manual_seed(0)
        net, iters, _ = build(a.impl, model, os.path.abspath(a.ref))
        net = net.to(dev)
        for th in [int(t) for t in a.threads.split(",")]:
            torch.set_num_threads(th)
            if a.train_crop:
                h, w = [int(v) for v in a.train_crop.split("x")]
                train_step(a, net, model, iters, h, w, th)
                continue
            net.eval()
            for size in a.sizes.split(","):
                h, w = [int(v) for v in size.split("x")]
                g = torch.Generator().manual_seed(1)
                img1 = (torch.rand(1, 3, h, w, generator=g) * 255).to(dev)
                img2 = (torch.rand(1, 3, h, w, generator=g) * 255).to(dev)
                with torch.no_grad():
                    net(img1, img2, iters=iters, test_mode=True)  # warm-up
                    sync()
                    times = []
                    for _ in range(a.runs):
                        t0 = time.perf_counter()
                        net(img1, img2, iters=iters, test_mode=True)
                        sync()
                        times.append((time.perf_counter() - t0) * 1e3)
                print("official %-11s %5dx%-5d threads %d iters %2d: %8.1f ms/pair (mean of %d), best %8.1f ms%s" %
                      (model, h, w, th, iters, sum(times) / len(times), len(times), min(times),
                       "" if dev.type == "cpu" else " on %s" % dev), flush=True)


def train_step(a, net, model, iters, h, w, th):
    import torch
    net.train()
    opt = torch.optim.AdamW(net.parameters(), lr=1e-4, weight_decay=1e-4, eps=1e-8)
    g = torch.Generator().manual_seed(2)
    b = a.train_batch
    img1 = (torch.rand(b, 3, h, w, generator=g) * 255).to(a.dev)
    img2 = (torch.rand(b, 3, h, w, generator=g) * 255).to(a.dev)
    gt = ((torch.rand(b, 2, h, w, generator=g) - 0.5) * 20).to(a.dev)
    valid = torch.ones(b, h, w, device=a.dev)
    times = []
    for step in range(a.train_steps + 1):
        a.sync()
        t0 = time.perf_counter()
        opt.zero_grad()
        if a.impl == "raft":
            loss = raft_loss(net(img1, img2, iters=iters), gt, valid)
        else:
            from loss import sequence_loss
            loss = sequence_loss(net(img1, img2, iters=iters, flow_gt=gt), gt, valid, 0.85)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
        a.sync()
        if step > 0:  # the first step pays for warm-up
            times.append(time.perf_counter() - t0)
    times.sort()
    print("official %-11s train %dx%d batch %d threads %d iters %2d: %8.3f s/step (median of %d)" %
          (model, h, w, b, th, iters, times[len(times) // 2], len(times)), flush=True)


if __name__ == "__main__":
    main()
