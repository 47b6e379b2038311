#!/usr/bin/python3
"""Train cinepilot's heading network: a box crop -> (cos, sin) of the image-space heading.

Data: crops rendered by the simulator's camera (sim::CameraSimulator::renderActorCrop) with
`render_heading_crops` (tools/heading/render_heading_crops.cpp), one directory for training and
one, rendered with another seed, for the held-out evaluation. Image-space heading is
wrapAngle(psi_actor_W - psi_camera_W) (0: moving away from the camera, pi: facing it, +pi/2:
moving to the image's left).

Input to the network: BGR crop resized (area averaging) to 32x32 by default (--input-px),
scaled to [0, 1], NCHW (what CnnHeadingEstimator feeds it; set cnn_input_size_px to match). Output: 2 values (cos, sin), not normalised: the loss is the
squared error to the unit vector, so an ambiguous crop gives a short vector (the C++ side
treats |v| < 0.2 as "unsure"). Augmentation: horizontal mirror (label -> -heading), brightness
and contrast jitter. Exported to ONNX opset 11 (loads in OpenCV 4.6 cv::dnn).

Usage (from the repository root; /usr/bin/python3 with Debian's python3-torch 1.13):
  build/tools/heading/render_heading_crops /tmp/heading_train --count 20000 --seed 1
  build/tools/heading/render_heading_crops /tmp/heading_test --count 3000 --seed 2
  /usr/bin/python3 tools/heading/train_heading.py /tmp/heading_train /tmp/heading_test \
      --out tools/heading/heading_cnn.onnx
"""

import argparse
import csv
import json
import math
import os
import sys
import time

import numpy as np
import torch
import torch.nn as nn

SIZE = 64      # rendered crop side


def load(directory, input_px):
    with open(os.path.join(directory, "labels.csv")) as f:
        rows = list(csv.DictReader(f))
    images = np.fromfile(os.path.join(directory, "images.u8"), dtype=np.uint8)
    n = len(rows)
    if images.size != n * SIZE * SIZE * 3:
        raise SystemExit(f"{directory}: images.u8 does not hold {n} crops of {SIZE}x{SIZE}")
    x = images.reshape(n, SIZE, SIZE, 3).transpose(0, 3, 1, 2).astype(np.float32) / 255.0
    f = SIZE // input_px
    if f > 1:  # box average = OpenCV's INTER_AREA for an integer factor (what C++ uses)
        x = x.reshape(n, 3, input_px, f, input_px, f).mean(axis=(3, 5))
    h = np.array([float(r["heading_rad"]) for r in rows], np.float32)
    kinds = np.array([r["kind"] for r in rows])
    return x, h, kinds


class HeadingNet(nn.Module):
    """A stride-2 stem and 3 stages of (stride-2 conv, conv), global average pool, linear:
    about 75k parameters, 4 MFLOPs per crop."""

    def __init__(self):
        super().__init__()

        def conv(cin, cout, stride):
            return [nn.Conv2d(cin, cout, 3, stride=stride, padding=1), nn.BatchNorm2d(cout),
                    nn.ReLU(inplace=True)]

        self.features = nn.Sequential(*conv(3, 16, 2), *conv(16, 32, 2), *conv(32, 32, 1),
                                      *conv(32, 48, 2), *conv(48, 48, 1), *conv(48, 64, 2),
                                      *conv(64, 64, 1))
        self.head = nn.Linear(64, 2)

    def forward(self, x):
        return self.head(self.features(x).mean(dim=(2, 3)))


def angle_errors_deg(pred, heading):
    a = np.arctan2(pred[:, 1], pred[:, 0])
    d = np.angle(np.exp(1j * (a - heading)))
    return np.abs(d) * 180 / math.pi


def evaluate(model, x, h, kinds, batch=512):
    model.eval()
    outs = []
    with torch.no_grad():
        for i in range(0, len(x), batch):
            outs.append(model(torch.from_numpy(x[i:i + batch])).numpy())
    pred = np.concatenate(outs)
    err = angle_errors_deg(pred, h)
    res = {"all": {"n": int(len(err)), "median_deg": float(np.median(err)),
                   "mean_deg": float(np.mean(err)), "p90_deg": float(np.percentile(err, 90)),
                   "within_30deg": float(np.mean(err < 30)), "within_45deg": float(np.mean(err < 45))}}
    for k in sorted(set(kinds)):
        e = err[kinds == k]
        res[k] = {"n": int(len(e)), "median_deg": float(np.median(e)), "mean_deg": float(np.mean(e))}
    return res, err


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("train_dir")
    ap.add_argument("test_dir")
    ap.add_argument("--out", default="tools/heading/heading_cnn.onnx")
    ap.add_argument("--epochs", type=int, default=6)
    ap.add_argument("--input-px", type=int, default=32, choices=[16, 32, 64],
                    help="network input side (crops are box-averaged down to it)")
    ap.add_argument("--limit", type=int, default=0, help="use only the first N training crops")
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()

    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(args.seed)
    x, h, kinds = load(args.train_dir, args.input_px)
    if args.limit > 0:
        x, h, kinds = x[:args.limit], h[:args.limit], kinds[:args.limit]
    xt, ht, kt = load(args.test_dir, args.input_px)
    print(f"[train_heading] {len(x)} training crops, {len(xt)} held-out crops", flush=True)
    target = np.stack([np.cos(h), np.sin(h)], 1).astype(np.float32)

    model = HeadingNet()
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    steps = args.epochs * math.ceil(len(x) / args.batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=steps)
    t0 = time.time()
    for epoch in range(args.epochs):
        model.train()
        perm = rng.permutation(len(x))
        total = 0.0
        for i in range(0, len(x), args.batch):
            idx = perm[i:i + args.batch]
            xb = x[idx].copy()
            yb = target[idx].copy()
            flip = rng.random(len(idx)) < 0.5  # mirror: heading -> -heading
            xb[flip] = xb[flip][:, :, :, ::-1]
            yb[flip, 1] *= -1
            gain = rng.uniform(0.7, 1.3, (len(idx), 1, 1, 1)).astype(np.float32)
            bias = rng.uniform(-0.1, 0.1, (len(idx), 1, 1, 1)).astype(np.float32)
            xb = np.clip(xb * gain + bias, 0, 1)
            pred = model(torch.from_numpy(np.ascontiguousarray(xb)))
            loss = ((pred - torch.from_numpy(yb)) ** 2).sum(1).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss) * len(idx)
        res, _ = evaluate(model, xt, ht, kt)
        print(f"[train_heading] epoch {epoch + 1}/{args.epochs} loss {total / len(x):.4f} "
              f"held-out median {res['all']['median_deg']:.1f} deg ({time.time() - t0:.0f} s)", flush=True)

    res, err = evaluate(model, xt, ht, kt)
    model.eval()
    dummy = torch.zeros(1, 3, args.input_px, args.input_px)
    tmp = args.out + ".tmp"
    torch.onnx.export(model, dummy, tmp, opset_version=11, input_names=["crop"],
                      output_names=["cos_sin"], do_constant_folding=True)
    os.replace(tmp, args.out)
    meta = {"model": os.path.basename(args.out),
            "input": f"BGR {args.input_px}x{args.input_px} (INTER_AREA), /255, NCHW",
            "output": "cos, sin of the image-space heading (unnormalised)",
            "train_crops": int(len(x)), "heldout_crops": int(len(xt)), "epochs": args.epochs,
            "train_dir": args.train_dir, "test_dir": args.test_dir, "heldout": res,
            "train_seconds": round(time.time() - t0, 1), "torch": torch.__version__}
    with open(os.path.splitext(args.out)[0] + ".json", "w") as f:
        json.dump(meta, f, indent=1)
    print("[train_heading] held-out:", json.dumps(res), flush=True)
    print(f"[train_heading] wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
