#!/usr/bin/python3
"""Cuts the simulator's actor billboards out of real photographs shipped by Debian packages.

The camera simulator (src/sim/camera_simulator.cpp) draws the actor as textured billboards
cut from photos of real people, a bicycle and a car, so that a real COCO detector (NanoDet)
recognises it. Nothing here is committed: the photos come from the Debian packages
`opencv-doc` (/usr/share/doc/opencv-doc/examples/data/vtest.avi, pedestrians filmed from a
first-floor window, i.e. from above like a drone) and `darknet` (/usr/share/darknet/data/
person.jpg, dog.jpg), both installed by tools/setup.sh, which runs this script.

For every source the box of the object was annotated by hand (below, in source pixels). The
alpha mask is computed here, once, with OpenCV's GrabCut initialised from that box (plus
hand-marked definite-background regions where another object overlaps, e.g. the dog in front
of the bicycle), cleaned (largest connected component, holes closed), feathered by one pixel,
and the cut-out is cropped to the mask's tight box, so that the billboard's rectangle in the
world is the rendered object's extent (the simulator's truth box).

Output (default <repo>/models/sim_assets, git-ignored): one RGBA PNG per cut-out and
`actors.txt`, one line per cut-out:  kind view height_m file [anchor_x]
  kind    person | bicycle | car
  view    the side of the object the photo shows, as the image-space heading of
          CameraTruth (back: it moves away from the camera; front: towards it; left: it moves
          to the image's left; right: to the image's right)
  height_m  the real height [m] of the cut-out's top edge above its bottom edge
  anchor_x  bicycle only: where the rider sits (the saddle), as a fraction of the width

Usage: /usr/bin/python3 tools/sim_assets/prepare_actor_assets.py [--out DIR] [--force]
       [--sheet FILE.png]   (also writes a contact sheet of all cut-outs, for review)
Exit code 0 when all cut-outs were written (or were already up to date), 3 when a source
photo is missing (the package is not installed), 1 on any other error.
"""

import argparse
import hashlib
import os
import sys

import cv2
import numpy as np

OPENCV_DATA = "/usr/share/doc/opencv-doc/examples/data"
DARKNET_DATA = "/usr/share/darknet/data"
VTEST = os.path.join(OPENCV_DATA, "vtest.avi")

# Version of the cutting procedure: bump when the code below changes what it writes, so that
# setup re-runs it on machines with an older cache.
VERSION = 1

# (name, kind, view, height_m, source, frame (video only), box x, y, w, h [px],
#  background boxes [(x, y, w, h)] that GrabCut must treat as definite background)
# Heights: people 1.70-1.80 m; the bicycle's top (saddle / handlebar) at 1.0 m; the pickup 1.8 m; the van 1.9 m
# (close to the simulated car: 4.2 m x 1.8 m x 1.55 m).
SOURCES = [
    ("person_side_a", "person", "left", 1.78, VTEST, 0, (636, 236, 54, 90), []),
    ("person_front_a", "person", "front", 1.76, VTEST, 0, (496, 153, 38, 84), []),
    ("person_back_a", "person", "back", 1.78, VTEST, 0, (248, 214, 40, 98), []),
    ("person_right_b", "person", "right", 1.80, VTEST, 150, (586, 224, 44, 96), []),
    ("person_back_b", "person", "back", 1.80, VTEST, 300, (308, 204, 42, 97), [(298, 194, 22, 30)]),
    ("person_front_b", "person", "front", 1.75, VTEST, 300, (579, 154, 38, 86), []),
    ("person_front_c", "person", "front", 1.70, VTEST, 300, (616, 156, 34, 84), []),
    ("person_right_c", "person", "right", 1.78, os.path.join(DARKNET_DATA, "person.jpg"), None,
     (186, 94, 94, 285), [(60, 262, 140, 82)]),
    # Bicycle (facing left: the handlebar is on the left); the sitting dog covers part of the
    # front wheel and is marked as background.
    ("bicycle_left", "bicycle", "left", 1.0, os.path.join(DARKNET_DATA, "dog.jpg"), None,
     (122, 134, 448, 290), [(212, 226, 86, 70), (138, 296, 168, 250), (424, 100, 28, 36)]),
    # A white pickup (facing right), and the white van of vtest.avi seen from its front-left.
    ("car_right", "car", "right", 1.8, os.path.join(DARKNET_DATA, "dog.jpg"), None,
     (464, 72, 232, 100), []),
    ("car_front", "car", "front", 1.9, VTEST, 0, (650, 42, 76, 58), []),
]


SADDLE_X = 425  # dog.jpg: the saddle's centre column [px]


def read_source(path, frame, cache):
    key = (path, frame)
    if key in cache:
        return cache[key]
    if frame is None:
        img = cv2.imread(path, cv2.IMREAD_COLOR)
    else:
        cap = cv2.VideoCapture(path)
        img = None
        for _ in range(frame + 1):
            ok, img = cap.read()
            if not ok:
                img = None
                break
        cap.release()
    cache[key] = img
    return img


def video_background(path):
    """Median of every 10th frame of a static-camera video: the empty scene."""
    cap = cv2.VideoCapture(path)
    frames, i = [], 0
    while True:
        ok, img = cap.read()
        if not ok:
            break
        if i % 10 == 0:
            frames.append(img)
        i += 1
    cap.release()
    if not frames:
        return None
    return np.median(np.stack(frames), axis=0).astype(np.uint8)


def is_yellow_wall(bgr):
    """The porch wall behind the bicycle of dog.jpg (saturated yellow): definite background."""
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    return (hsv[:, :, 0] >= 18) & (hsv[:, :, 0] <= 38) & (hsv[:, :, 1] > 70) & (hsv[:, :, 2] > 90)


def repair_front_wheel(img, roi, alpha, x0, y0):
    """The dog of dog.jpg sits in front of the bicycle's front wheel. Its rim and tyre (and
    hub) are re-drawn from the fully visible rear wheel's annulus, moved by the wheelbase
    measured on the photo: rear hub (473, 330), front hub (217, 327), radius 92 px."""
    rear, front, r = (473, 330), (217, 327), 92.0
    dx, dy = front[0] - rear[0], front[1] - rear[1]
    h, w = alpha.shape
    yy, xx = np.mgrid[0:h, 0:w]
    d = np.hypot(xx + x0 - front[0], yy + y0 - front[1])
    ring = ((d > 0.8 * r) & (d < 1.03 * r)) | (d < 0.1 * r)
    sx = np.clip(xx + x0 - dx, 0, img.shape[1] - 1)
    sy = np.clip(yy + y0 - dy, 0, img.shape[0] - 1)
    # Only where the rear wheel itself is foreground (its tyre, not the wall behind it).
    rear_fg = np.zeros_like(alpha)
    inside = (sx - x0 >= 0) & (sx - x0 < w) & (sy - y0 >= 0) & (sy - y0 < h)
    rear_fg[inside] = alpha[(sy - y0)[inside], (sx - x0)[inside]]
    take = ring & (alpha < 128) & (rear_fg >= 128)
    roi = roi.copy()
    alpha = alpha.copy()
    roi[take] = img[sy[take], sx[take]]
    alpha[take] = 255
    return roi, alpha


def cut(img, box, background, upscale, empty_scene=None, key_yellow=False, repair=None):
    """GrabCut inside a margin around `box`; returns (BGRA crop, tight box in source px).

    With `empty_scene` (the static video's median frame) the pixels that differ strongly from
    it seed GrabCut as foreground and those that match it as probable background: people in
    grey coats on a grey road are then cut cleanly, which a box alone does not achieve."""
    x, y, w, h = box
    m = max(8, int(0.15 * max(w, h)))
    x0, y0 = max(0, x - m), max(0, y - m)
    x1, y1 = min(img.shape[1], x + w + m), min(img.shape[0], y + h + m)
    roi = img[y0:y1, x0:x1]
    # Small video people are upscaled first: GrabCut's colour models need some pixels.
    big = cv2.resize(roi, None, fx=upscale, fy=upscale, interpolation=cv2.INTER_CUBIC)
    mask = np.full(big.shape[:2], cv2.GC_BGD, np.uint8)
    bx, by = int((x - x0) * upscale), int((y - y0) * upscale)
    mask[by:by + int(h * upscale), bx:bx + int(w * upscale)] = cv2.GC_PR_FGD
    if empty_scene is not None:
        diff = cv2.absdiff(roi, empty_scene[y0:y1, x0:x1]).max(axis=2)
        diff = cv2.resize(diff, (big.shape[1], big.shape[0]), interpolation=cv2.INTER_LINEAR)
        inside = mask == cv2.GC_PR_FGD
        mask[inside & (diff < 14)] = cv2.GC_PR_BGD
        mask[inside & (diff > 45)] = cv2.GC_FGD
    if key_yellow:
        # The bicycle is mostly thin tubes, spokes and tyres over a busy background: a box
        # alone gives GrabCut too little. Seeds: red frame paint and near-black tyres,
        # handlebar tape and saddle are foreground, the yellow wall background, the rest of
        # the box probably background.
        hsv = cv2.cvtColor(big, cv2.COLOR_BGR2HSV)
        red = ((hsv[:, :, 0] < 8) | (hsv[:, :, 0] > 170)) & (hsv[:, :, 1] > 120) & (hsv[:, :, 2] > 60)
        dark = hsv[:, :, 2] < 45
        inside = mask == cv2.GC_PR_FGD
        mask[inside] = cv2.GC_PR_BGD
        mask[inside & (red | dark)] = cv2.GC_FGD
        wall = cv2.resize(is_yellow_wall(roi).astype(np.uint8), (big.shape[1], big.shape[0]),
                          interpolation=cv2.INTER_NEAREST) > 0
        mask[wall] = cv2.GC_BGD
    for (qx, qy, qw, qh) in background:
        ax, ay = int((qx - x0) * upscale), int((qy - y0) * upscale)
        mask[max(0, ay):max(0, ay + int(qh * upscale)), max(0, ax):max(0, ax + int(qw * upscale))] = cv2.GC_BGD
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(7)  # GrabCut's k-means initialisation: deterministic output
    cv2.grabCut(big, mask, None, bgd, fgd, 6, cv2.GC_INIT_WITH_MASK)
    fg = np.where((mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD), 255, 0).astype(np.uint8)
    # Largest connected component, holes closed (thin bicycle parts: a small closing kernel).
    n, labels, stats, _ = cv2.connectedComponentsWithStats(fg, 8)
    if n <= 1:
        raise RuntimeError("GrabCut found no foreground")
    if key_yellow:  # a bicycle falls apart into tubes and tyre arcs: keep every sizeable part
        keep = [i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= 40]
        fg = np.where(np.isin(labels, keep), 255, 0).astype(np.uint8)
    else:
        biggest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        fg = np.where(labels == biggest, 255, 0).astype(np.uint8)
    if not key_yellow:  # closing would fill the gaps between a wheel's spokes
        fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5)))
    small = cv2.resize(fg, (roi.shape[1], roi.shape[0]), interpolation=cv2.INTER_AREA)
    if repair is not None:
        roi, small = repair(img, roi, small, x0, y0)
    alpha = cv2.GaussianBlur(small, (3, 3), 0.7)  # one-pixel feather: no jagged edge
    ys, xs = np.nonzero(alpha > 127)
    if len(xs) == 0:
        raise RuntimeError("empty mask")
    tx0, tx1, ty0, ty1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
    bgra = np.dstack([roi, alpha])[ty0:ty1, tx0:tx1].copy()
    # Transparent pixels carry no colour (no fringe when the renderer interpolates).
    bgra[bgra[:, :, 3] == 0, :3] = 0
    return bgra, (x0 + tx0, y0 + ty0, tx1 - tx0, ty1 - ty0)


def digest():
    h = hashlib.sha256()
    h.update(repr((VERSION, SOURCES)).encode())
    return h.hexdigest()[:16]


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(os.path.dirname(here))
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join(root, "models", "sim_assets"))
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--sheet", default="")
    args = ap.parse_args()

    manifest = os.path.join(args.out, "actors.txt")
    stamp = "# sim actor billboards, procedure " + digest()
    if not args.force and not args.sheet and os.path.isfile(manifest):
        with open(manifest) as f:
            lines = f.read().splitlines()
        files = [l.split()[3] for l in lines if l and not l.startswith("#")]
        if lines and lines[0] == stamp and all(os.path.isfile(os.path.join(args.out, p)) for p in files):
            print("[sim_assets] up to date: %s (%d cut-outs)" % (args.out, len(files)))
            return 0

    missing = sorted({s[4] for s in SOURCES if not os.path.isfile(s[4])})
    if missing:
        print("[sim_assets] ERROR: source photos missing (install the Debian packages opencv-doc "
              "and darknet, e.g. bash tools/setup.sh): " + ", ".join(missing), file=sys.stderr)
        return 3
    os.makedirs(args.out, exist_ok=True)
    cache, empties = {}, {}
    rows, tiles = [], []
    for (name, kind, view, height_m, src, frame, box, bg) in SOURCES:
        img = read_source(src, frame, cache)
        if img is None:
            print("[sim_assets] ERROR: cannot read %s (frame %s)" % (src, frame), file=sys.stderr)
            return 1
        upscale = 4.0 if max(box[2], box[3]) < 150 else 1.0
        empty = None
        if frame is not None and kind == "person":  # the parked van never moves: no seeds
            if src not in empties:
                empties[src] = video_background(src)
            empty = empties[src]
        is_bike = name == "bicycle_left"
        bgra, tight = cut(img, box, bg, upscale, empty, key_yellow=is_bike,
                          repair=repair_front_wheel if is_bike else None)
        fname = name + ".png"
        cv2.imwrite(os.path.join(args.out, fname), bgra)
        row = "%s %s %.2f %s" % (kind, view, height_m, fname)
        if kind == "bicycle":  # the saddle's x (source px 425) in the cut-out
            row += " %.3f" % ((SADDLE_X - tight[0]) / float(tight[2]))
        rows.append(row)
        print("[sim_assets] %-16s %-7s %-5s %3d x %3d px from %s%s (tight box %s)" %
              (name, kind, view, bgra.shape[1], bgra.shape[0], os.path.basename(src),
               "" if frame is None else " frame %d" % frame, tight))
        if args.sheet:
            a = bgra[:, :, 3:4].astype(np.float32) / 255
            chk = np.zeros(bgra.shape[:2] + (3,), np.uint8)
            chk[:] = (60, 140, 80)  # grass green: what the simulator composites onto
            tile = (bgra[:, :, :3] * a + chk * (1 - a)).astype(np.uint8)
            s = 240.0 / tile.shape[0]
            tiles.append(cv2.resize(tile, (max(1, int(tile.shape[1] * s)), 240)))
    with open(manifest, "w") as f:
        f.write(stamp + "\n# kind view height_m file [anchor_x]\n" + "\n".join(rows) + "\n")
    print("[sim_assets] wrote %d cut-outs and %s" % (len(rows), manifest))
    if args.sheet:
        cv2.imwrite(args.sheet, np.hstack(tiles))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except Exception as e:  # a clear message, not a traceback, in setup's log
        print("[sim_assets] ERROR: %s" % e, file=sys.stderr)
        sys.exit(1)
