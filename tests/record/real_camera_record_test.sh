#!/usr/bin/env bash
# A recording of real sensors (a VLP-16 capture, real drone footage, a fixed pose; lock-step)
# carries the camera's own calibration in /cinepilot/camera/camera_info and its mount in
# /tf_static: first without a `camera:` section (the 80-degree pinhole at the stream's size,
# what the vision stage falls back to), then with one (intrinsics, distortion, mount as
# configured). The first bag is then replayed through --replay: it must give a map.
# Usage: real_camera_record_test.sh CINEPILOT SOURCE_DIR
set -u
exe="$1"; src="$2"
data="$src/../shared/data"
pcap="$data/lidar/vlp16-lidar-utils-velodyne_vlp16.pcap"
frames="$data/video/uav123/person12_1/img/%06d.jpg"
if [ ! -f "$pcap" ] || [ ! -d "$data/video/uav123/person12_1/img" ]; then
  echo "SKIP: real sensor data not found under $data"; exit 77
fi
if ! ls "$src"/models/*.onnx >/dev/null 2>&1; then
  echo "SKIP: no detector model in $src/models (run tools/setup.sh)"; exit 77
fi
py=/usr/bin/python3
if ! $py -c 'import rosbag' 2>/dev/null; then echo "SKIP: /usr/bin/python3 has no rosbag"; exit 77; fi
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
cd "$src" || fail "no source dir $src"  # the detector model path is relative (models/)
run() {  # run NAME [flags...]
  local name="$1"; shift
  "$exe" --lidar "vlp16:pcap://$pcap" --camera "file:$frames" --camera-fps 10 \
    --flight fixed:0,0,10,0,45 --detector dnn --duration 2 --out "$work/$name" --quiet --no-pictures \
    --record "$work/$name.bag" "$@" > "$work/$name.log" 2>&1 || { cat "$work/$name.log"; fail "$name run failed"; }
}

run fallback
cat > "$work/camera.yaml" <<'EOF'
camera:
  width: 1280
  height: 720
  fx: 1010.5
  fy: 1012.25
  cx: 641.5
  cy: 359.75
  distortion: [-0.12, 0.031, 0.0004, -0.0002, 0.0]
  mount: {xyz: [0.02, 0.0, -0.03], rpy_deg: [0.0, 2.0, 0.0]}
EOF
run calibrated --config "$work/camera.yaml"

$py - "$work" <<'PY' || exit 1
import math, sys
import numpy as np
import rosbag
w = sys.argv[1]
def fail(m):
    print("FAIL:", m); sys.exit(1)
def read(name):
    infos, statics, frames = [], [], 0
    with rosbag.Bag("%s/%s.bag" % (w, name)) as bag:
        for topic, m, _ in bag.read_messages():
            if topic == "/cinepilot/camera/camera_info": infos.append(m)
            elif topic == "/tf_static": statics.extend(m.transforms)
            elif topic == "/cinepilot/camera/image": frames += 1
    if not infos or len(infos) != frames: fail("%s: %d camera_info for %d frames" % (name, len(infos), frames))
    return infos, {(t.header.frame_id, t.child_frame_id): t.transform for t in statics}

# 1. No camera: section: the pinhole of 80 deg horizontal field of view at 1280x720.
infos, statics = read("fallback")
f = 640.0 / math.tan(math.radians(40.0))
for i in infos:
    if (i.width, i.height) != (1280, 720): fail("fallback: size %dx%d" % (i.width, i.height))
    if abs(i.K[0] - f) > 1e-9 or abs(i.K[4] - f) > 1e-9: fail("fallback: fx, fy %r %r, expected %r" % (i.K[0], i.K[4], f))
    if any(abs(d) > 0 for d in i.D): fail("fallback: distortion %r" % (i.D,))
    if i.header.frame_id != "camera" or i.distortion_model != "plumb_bob": fail("fallback: header/model")
q = statics[("gimbal", "camera")].rotation
R_G_C = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)  # optical -> gimbal (frames.hpp)
def rot(q):
    x, y, z, s = q.x, q.y, q.z, q.w
    return np.array([[1-2*(y*y+z*z), 2*(x*y-z*s), 2*(x*z+y*s)], [2*(x*y+z*s), 1-2*(x*x+z*z), 2*(y*z-x*s)],
                     [2*(x*z-y*s), 2*(y*z+x*s), 1-2*(x*x+y*y)]])
if np.abs(rot(q) - R_G_C).max() > 1e-9: fail("fallback: gimbal->camera rotation\n%s" % rot(q))

# 2. The configured calibration: K, D as given (the frames are recorded as captured), mount.
infos, statics = read("calibrated")
for i in infos:
    if list(i.K) != [1010.5, 0, 641.5, 0, 1012.25, 359.75, 0, 0, 1]: fail("calibrated: K %r" % (i.K,))
    if list(i.D) != [-0.12, 0.031, 0.0004, -0.0002, 0.0]: fail("calibrated: D %r" % (i.D,))
t = statics[("gimbal", "camera")]
if abs(t.translation.x - 0.02) > 1e-12 or abs(t.translation.z + 0.03) > 1e-12: fail("calibrated: mount xyz")
p = math.radians(2.0)
R_pitch = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
if np.abs(rot(t.rotation) - R_pitch @ R_G_C).max() > 1e-9: fail("calibrated: mount rotation")
print("camera_info: fallback fx %.3f px, configured K/D/mount exact, %d frames" % (f, len(infos)))
PY

# 3. The recording replays (the bag is the LiDAR, camera and vehicle): a map again.
"$exe" --replay "$work/fallback.bag" --detector dnn --quiet --no-pictures --out "$work/replay" \
  > "$work/replay.log" 2>&1 || { cat "$work/replay.log"; fail "replay failed"; }
$py - "$work/fallback/report.json" "$work/replay/report.json" <<'PY' || exit 1
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
print("run: %d revolutions, %d voxels, %d frames; replay: %d revolutions, %d voxels, %d frames" % (
    a["lidar"]["revolutions"], a["map"]["occupied_voxels"], a["camera_frames"],
    b["lidar"]["revolutions"], b["map"]["occupied_voxels"], b["camera_frames"]))
if b["map"]["occupied_voxels"] < 100 or b["camera_frames"] < 1: print("FAIL: the replay built no map"); sys.exit(1)
PY
echo PASS
