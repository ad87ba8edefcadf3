#!/usr/bin/env python3
"""Export Depth-Anything V2 to the TorchScript file `flowanything generate --depth-model` loads.

The file maps Tensor[1, 3, H, W] (RGB in 0..1, ImageNet mean/std) to Tensor[1, 1, H, W]: relative
inverse depth (larger = nearer) for the relative models, metric depth in metres for the metric
fine-tunes. DINOv2's position-embedding interpolation and the DPT head turn the input size into
Python numbers, so a traced file works at the size it was traced at only: 518x518 by default
(`--depth-model-kind depth-anything-v2`); trace at, say, --width 686 --height 518 and pass
`--depth-model-kind depth-anything-v2@686x518` (both multiples of 14) to keep a 4:3 aspect ratio.

Run with the Python whose torch matches the LibTorch FlowAnything is built with (Debian 12:
/usr/bin/python3 with python3-torch 1.13) so that the file uses no operator LibTorch 1.13 lacks,
from a clone of the Depth-Anything-V2 repository (pure PyTorch; xFormers is switched off, its
memory-efficient attention is not a TorchScript operator):

  /usr/bin/python3 tools/export/export_depth_anything_v2.py --repo ~/Depth-Anything-V2 \\
      --encoder vits --checkpoint depth_anything_v2_vits.pth --out da2_small_518.pt
  # metric fine-tunes live in the repository's metric_depth/ folder and need --max-depth (20 indoor, 80 outdoor)
  /usr/bin/python3 tools/export/export_depth_anything_v2.py --repo ~/Depth-Anything-V2/metric_depth \\
      --encoder vits --checkpoint depth_anything_v2_metric_hypersim_vits.pth --max-depth 20 --out da2_metric.pt
  # a tiny ViT/14 stand-in with random weights (same contract; proves the export path; used by the tests)
  /usr/bin/python3 tools/export/export_depth_anything_v2.py --standin --width 56 --height 42 --out standin.pt
"""
import argparse
import sys

import torch
import torch.nn.functional as F

CONFIGS = {
    "vits": {"encoder": "vits", "features": 64, "out_channels": [48, 96, 192, 384]},
    "vitb": {"encoder": "vitb", "features": 128, "out_channels": [96, 192, 384, 768]},
    "vitl": {"encoder": "vitl", "features": 256, "out_channels": [256, 512, 1024, 1024]},
}


class TinyViTDepth(torch.nn.Module):
    """A two-layer ViT with 14-pixel patches and a conv head: B x H x W out, like DepthAnythingV2."""

    def __init__(self, height: int, width: int):
        super().__init__()
        from torchvision.models.vision_transformer import Encoder
        self.ph, self.pw = height // 14, width // 14
        self.patch = torch.nn.Conv2d(3, 32, 14, stride=14)
        self.encoder = Encoder(self.ph * self.pw, num_layers=2, num_heads=2, hidden_dim=32, mlp_dim=64,
                               dropout=0.0, attention_dropout=0.0)
        self.head = torch.nn.Conv2d(32, 1, 3, padding=1)

    def forward(self, x):
        t = self.encoder(self.patch(x).flatten(2).transpose(1, 2))
        f = t.transpose(1, 2).reshape(x.shape[0], 32, self.ph, self.pw)
        out = F.interpolate(self.head(f), (self.ph * 14, self.pw * 14), mode="bilinear", align_corners=True)
        return F.relu(out).squeeze(1)


class DepthContract(torch.nn.Module):
    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, x):
        return self.model(x).unsqueeze(1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repo", help="the Depth-Anything-V2 repository (or its metric_depth/ folder)")
    ap.add_argument("--encoder", choices=sorted(CONFIGS), default="vits")
    ap.add_argument("--checkpoint", help="the released .pth (a plain state_dict)")
    ap.add_argument("--max-depth", type=float, help="metric models only: 20 (Hypersim) or 80 (Virtual KITTI)")
    ap.add_argument("--standin", action="store_true", help="a tiny random ViT/14 of the same contract")
    ap.add_argument("--width", type=int, default=518)
    ap.add_argument("--height", type=int, default=518)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    if args.width % 14 or args.height % 14:
        ap.error("--width and --height must be multiples of 14")
    torch.manual_seed(0)
    if args.standin:
        model = TinyViTDepth(args.height, args.width)
    else:
        if not args.repo or not args.checkpoint:
            ap.error("give --repo and --checkpoint, or --standin")
        sys.path.insert(0, args.repo)
        from depth_anything_v2.dpt import DepthAnythingV2  # noqa: E402 (the Depth-Anything-V2 repository)
        for name, module in list(sys.modules.items()):
            if name.startswith("depth_anything_v2") and hasattr(module, "XFORMERS_AVAILABLE"):
                module.XFORMERS_AVAILABLE = False
        kwargs = dict(CONFIGS[args.encoder])
        if args.max_depth:
            kwargs["max_depth"] = args.max_depth
        model = DepthAnythingV2(**kwargs)
        state = torch.load(args.checkpoint, map_location="cpu")
        model.load_state_dict(dict(state))
    model = DepthContract(model).eval()
    example = torch.rand(1, 3, args.height, args.width)
    with torch.no_grad():
        traced = torch.jit.trace(model, example, check_trace=False)
        expected, got = model(example), traced(example)
    if tuple(got.shape) != (1, 1, args.height, args.width):
        print(f"export_depth_anything_v2: output shape {tuple(got.shape)}", file=sys.stderr)
        return 1
    error = (got - expected).abs().max().item() / max(expected.abs().max().item(), 1e-6)
    if error > 1e-4:
        print(f"export_depth_anything_v2: traced output differs from eager by {error:.2e}", file=sys.stderr)
        return 1
    traced.save(args.out)
    print(f"export_depth_anything_v2: wrote {args.out} (torch {torch.__version__}, "
          f"{'stand-in' if args.standin else args.encoder}, {args.width}x{args.height})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
