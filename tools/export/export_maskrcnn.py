#!/usr/bin/env python3
"""Export a torchvision Mask R-CNN to the TorchScript file `flowanything generate --seg-model` loads.

The exported module follows FlowAnything's segmentation contract (docs/models.md):

    forward(image: Tensor[1, 3, H, W] float32, RGB in 0..1) -> (masks: Tensor[N, H, W] in 0..1,
                                                             scores: Tensor[N])

Run it with the Python whose torch matches the LibTorch FlowAnything is built with (Debian 12:
/usr/bin/python3 with python3-torch 1.13 and python3-torchvision 0.14), so the file uses no
operator newer than the loader knows.

  # the real model: COCO weights saved beforehand as a plain state_dict (torch.save(model.state_dict(), P))
  /usr/bin/python3 tools/export/export_maskrcnn.py --weights maskrcnn_coco_state_dict.pth --out maskrcnn.pt
  # the same architecture with random weights (proves the export path; detects nothing useful)
  /usr/bin/python3 tools/export/export_maskrcnn.py --random --out maskrcnn_random.pt
  # a tiny Mask R-CNN (small backbone, 64..128 px internal size) for fast tests
  /usr/bin/python3 tools/export/export_maskrcnn.py --arch tiny --random --out tiny.pt
"""
import argparse
import sys
import warnings
from typing import List, Tuple

import torch
import torchvision
from torchvision.models.detection import MaskRCNN, maskrcnn_resnet50_fpn
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.ops import MultiScaleRoIAlign


class SegContract(torch.nn.Module):
    """(1x3xHxW RGB 0..1) -> (masks NxHxW, scores N) with torchvision's detection output inside."""

    keep_labels: List[int]

    def __init__(self, model: torch.nn.Module, keep_labels: List[int]):
        super().__init__()
        self.model = model
        self.keep_labels = keep_labels  # COCO category ids to keep; empty = all

    def forward(self, image: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        images: List[torch.Tensor] = [image[0]]
        _, detections = self.model(images)
        d = detections[0]
        masks = d["masks"][:, 0]
        scores = d["scores"]
        if len(self.keep_labels) > 0:
            keep = torch.zeros_like(scores, dtype=torch.bool)
            for label in self.keep_labels:
                keep = keep | (d["labels"] == label)
            masks = masks[keep]
            scores = scores[keep]
        return masks, scores


def tiny_maskrcnn() -> torch.nn.Module:
    backbone = torch.nn.Sequential(
        torch.nn.Conv2d(3, 8, 3, stride=2, padding=1), torch.nn.ReLU(),
        torch.nn.Conv2d(8, 16, 3, stride=2, padding=1), torch.nn.ReLU(),
        torch.nn.Conv2d(16, 16, 3, stride=2, padding=1), torch.nn.ReLU())
    backbone.out_channels = 16
    anchors = AnchorGenerator(sizes=((16, 32, 64),), aspect_ratios=((0.5, 1.0, 2.0),))
    return MaskRCNN(backbone, num_classes=3, min_size=64, max_size=128,
                    rpn_anchor_generator=anchors,
                    box_roi_pool=MultiScaleRoIAlign(["0"], 7, 2),
                    mask_roi_pool=MultiScaleRoIAlign(["0"], 14, 2),
                    rpn_pre_nms_top_n_test=50, rpn_post_nms_top_n_test=20,
                    box_detections_per_img=10, representation_size=32)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--arch", choices=["maskrcnn_resnet50_fpn", "tiny"], default="maskrcnn_resnet50_fpn")
    ap.add_argument("--weights", help="a state_dict saved with torch.save(model.state_dict(), PATH)")
    ap.add_argument("--random", action="store_true", help="random weights (no download, no file)")
    ap.add_argument("--keep-labels", default="", help="comma-separated category ids to keep (default: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    if bool(args.weights) == bool(args.random):
        ap.error("give exactly one of --weights PATH and --random")
    torch.manual_seed(args.seed)
    warnings.filterwarnings("ignore", message="RCNN always returns")
    if args.arch == "tiny":
        model = tiny_maskrcnn()
    else:
        # weights=None and weights_backbone=None: nothing is downloaded.
        model = maskrcnn_resnet50_fpn(weights=None, weights_backbone=None)
    if args.weights:
        state = torch.load(args.weights, map_location="cpu")
        if isinstance(state, dict) and "model" in state and isinstance(state["model"], dict):
            state = state["model"]
        model.load_state_dict(dict(state))
    model.eval()
    keep = [int(v) for v in args.keep_labels.split(",") if v.strip()]
    scripted = torch.jit.script(SegContract(model, keep))
    # Check the contract once before writing.
    with torch.no_grad():
        masks, scores = scripted(torch.rand(1, 3, 96, 128))
    if masks.dim() != 3 or masks.shape[1:] != (96, 128) or scores.shape[0] != masks.shape[0]:
        print(f"export_maskrcnn: unexpected output shapes {tuple(masks.shape)} {tuple(scores.shape)}", file=sys.stderr)
        return 1
    scripted.save(args.out)
    print(f"export_maskrcnn: wrote {args.out} (torch {torch.__version__}, torchvision {torchvision.__version__}, "
          f"{args.arch}, {'random' if args.random else args.weights} weights)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
