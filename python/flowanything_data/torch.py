"""A PyTorch Dataset over a generated dataset, shaped as the official RAFT / SEA-RAFT FlowDataset
items: (img1, img2, flow, valid) with img 3xHxW float 0..255, flow 2xHxW float, valid HxW float.
valid honours valid.png and, as the official loaders, drops |u| or |v| >= 1000."""
import numpy as np
import torch as _torch
from torch.utils.data import Dataset as _Dataset

from . import open_dataset


class FlowAnythingDataset(_Dataset):
    def __init__(self, root, augment=None):
        """augment: None, or a callable (img1, img2, flow, valid) -> the same (numpy, HxWxC)."""
        self.data = open_dataset(root)
        self.augment = augment

    def __len__(self):
        return len(self.data)

    def __getitem__(self, i):
        s = self.data.read(i)
        img1, img2, flow = s["img1"], s["img2"], s["flow"]
        valid = s["valid"] if s["valid"] is not None else np.ones(flow.shape[:2], bool)
        valid = valid & (np.abs(flow[..., 0]) < 1000) & (np.abs(flow[..., 1]) < 1000) & np.isfinite(flow).all(-1)
        if self.augment is not None:
            img1, img2, flow, valid = self.augment(img1, img2, flow, valid)
        img1 = _torch.from_numpy(np.ascontiguousarray(img1)).permute(2, 0, 1).float()
        img2 = _torch.from_numpy(np.ascontiguousarray(img2)).permute(2, 0, 1).float()
        flow = _torch.from_numpy(np.ascontiguousarray(flow)).permute(2, 0, 1).float()
        return img1, img2, flow, _torch.from_numpy(np.ascontiguousarray(valid)).float()
