#!/usr/bin/env python3
"""Export an AdaMPI MPIPredictor to the TorchScript file `flowanything generate --mpi-model` loads.

FlowAnything's network-MPI contract (docs/models.md):

    forward(image:  Tensor[1, 3, H, W]  RGB in 0..1,
            disp:   Tensor[1, 1, H, W]  disparity / its maximum (1 = nearest),
            planes: Tensor[1, N]        the run's plane disparities, same units, front to back)
      -> (mpi:       Tensor[1, S, 4, H, W]  RGB in 0..1 and density sigma per plane,
          mpi_disp:  Tensor[1, S]           the model's own plane disparities, front to back)

AdaMPI chooses its own (adaptive) planes, so it ignores `planes` and returns S = its num_planes
disparities; FlowAnything renders those planes. AdaMPI is traced at one working size (--width,
--height; 384x256 is its training size); the wrapper, scripted around the traced network, resizes
any input to that size and the planes back, so the file accepts every image size.

Run with the Python whose torch matches the LibTorch FlowAnything is built with (Debian 12:
/usr/bin/python3, python3-torch 1.13), from a clone of the AdaMPI repository:

  /usr/bin/python3 tools/export/export_adampi.py --repo ~/AdaMPI --checkpoint adampiweight/adampi_64p.pth --out adampi.pt
  # a small stand-in network of the same interface, random weights (proves the export path; used by the tests)
  /usr/bin/python3 tools/export/export_adampi.py --standin --planes 4 --width 64 --height 48 --out standin.pt
"""
import argparse
import sys
from typing import List, Tuple

import torch
import torch.nn.functional as F


class StandinMPIPredictor(torch.nn.Module):
    """AdaMPI's interface: (src_imgs [b,3,h,w], src_depths [b,1,h,w]) -> ([b,s,4,h,w], [b,s])."""

    def __init__(self, num_planes: int):
        super().__init__()
        self.num_planes = num_planes
        self.net = torch.nn.Sequential(torch.nn.Conv2d(4, 16, 3, padding=1), torch.nn.ReLU(),
                                       torch.nn.Conv2d(16, 4 * num_planes, 3, padding=1))

    def forward(self, src_imgs: torch.Tensor, src_depths: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        b, _, h, w = src_imgs.shape
        y = self.net(torch.cat([src_imgs, src_depths], 1)).reshape(b, self.num_planes, 4, h, w)
        rgb = torch.sigmoid(y[:, :, 0:3])
        sigma = F.relu(y[:, :, 3:4])
        disp = torch.linspace(1.0, 0.001, self.num_planes + 2)[1:-1].unsqueeze(0).repeat(b, 1)
        return torch.cat([rgb, sigma], 2), disp


class MpiContract(torch.nn.Module):
    height: int
    width: int

    def __init__(self, net: torch.nn.Module, height: int, width: int):
        super().__init__()
        self.net = net
        self.height = height
        self.width = width

    def forward(self, image: torch.Tensor, disp: torch.Tensor, planes: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        h = image.shape[2]
        w = image.shape[3]
        size: List[int] = [self.height, self.width]
        x = F.interpolate(image, size=size, mode="bilinear", align_corners=True)
        d = F.interpolate(disp, size=size, mode="bilinear", align_corners=True)
        mpi, mpi_disp = self.net(x, d)
        s = mpi.shape[1]
        mpi = F.interpolate(mpi.reshape(1, s * 4, self.height, self.width), size=[h, w], mode="bilinear",
                            align_corners=True).reshape(1, s, 4, h, w)
        return mpi, mpi_disp.reshape(1, s)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repo", help="a clone of the AdaMPI repository (for model/AdaMPI.py)")
    ap.add_argument("--checkpoint", help="AdaMPI checkpoint (a dict with 'weight' and 'num_planes')")
    ap.add_argument("--standin", action="store_true", help="a small random network of AdaMPI's interface")
    ap.add_argument("--planes", type=int, default=4, help="stand-in planes")
    ap.add_argument("--width", type=int, default=384)
    ap.add_argument("--height", type=int, default=256)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    torch.manual_seed(0)
    if args.standin:
        net = StandinMPIPredictor(args.planes)
    else:
        if not args.repo or not args.checkpoint:
            ap.error("give --repo and --checkpoint, or --standin")
        sys.path.insert(0, args.repo)
        from model.AdaMPI import MPIPredictor  # noqa: E402 (the AdaMPI repository)
        ckpt = torch.load(args.checkpoint, map_location="cpu")
        net = MPIPredictor(width=args.width, height=args.height, num_planes=ckpt["num_planes"])
        net.load_state_dict(dict(ckpt["weight"]))
    net.eval()
    example = (torch.rand(1, 3, args.height, args.width), torch.rand(1, 1, args.height, args.width))
    with torch.no_grad():
        traced = torch.jit.trace(net, example, check_trace=False)
        module = torch.jit.script(MpiContract(traced, args.height, args.width))
        # Check the contract at another size before writing.
        mpi, disp = module(torch.rand(1, 3, 40, 56), torch.rand(1, 1, 40, 56), torch.rand(1, 8))
    if mpi.dim() != 5 or mpi.shape[0] != 1 or mpi.shape[2] != 4 or tuple(mpi.shape[3:]) != (40, 56) or \
            tuple(disp.shape) != (1, mpi.shape[1]):
        print(f"export_adampi: unexpected output shapes {tuple(mpi.shape)} {tuple(disp.shape)}", file=sys.stderr)
        return 1
    module.save(args.out)
    print(f"export_adampi: wrote {args.out} (torch {torch.__version__}, {mpi.shape[1]} planes, "
          f"traced at {args.width}x{args.height})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
