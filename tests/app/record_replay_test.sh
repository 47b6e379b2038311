#!/usr/bin/env bash
# Records a lock-step simulated run with the default `--record` (lossless raw frames), replays
# the bag alone (--replay), and checks that the replay reproduces the run: same plans (count,
# times, costs and every waypoint to the last bit), same actor estimates, same map. Then opens
# the bag with Debian's python3-rosbag and checks the standard topics and types.
# Usage: record_replay_test.sh CINEPILOT SECONDS
set -u
exe="$1"; secs="${2:-6}"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
"$exe" --duration "$secs" --quiet --no-pictures --out "$work/run" --record "$work/run.bag" \
  > "$work/run.log" 2>&1 || { cat "$work/run.log"; echo "FAIL: recorded run"; exit 1; }
# The replay is recorded too: its /cinepilot/plan messages carry every waypoint (float64).
"$exe" --replay "$work/run.bag" --duration "$secs" --quiet --no-pictures --out "$work/replay" \
  --record "$work/replay.bag" \
  > "$work/replay.log" 2>&1 || { cat "$work/replay.log"; echo "FAIL: replay"; exit 1; }
/usr/bin/python3 - "$work" <<'PY' || exit 1
import json, sys
w = sys.argv[1]
a = json.load(open(w + "/run/report.json")); b = json.load(open(w + "/replay/report.json"))
pa, pb = a["series"]["plans"], b["series"]["plans"]
def fail(m):
    print("FAIL:", m); sys.exit(1)
if len(pa) < 10 or len(pa) != len(pb): fail("plans %d recorded vs %d replayed" % (len(pa), len(pb)))
for i, (x, y) in enumerate(zip(pa, pb)):
    if x["t"] != y["t"] or x["total"] != y["total"]: fail("plan %d differs: %s vs %s" % (i, x, y))
ea = [f.get("est") for f in a["series"]["actor"]]; eb = [f.get("est") for f in b["series"]["actor"]]
if ea != eb: fail("actor estimates differ")
if a["map"]["occupied_voxels"] != b["map"]["occupied_voxels"]: fail("maps differ")
for k in ("lidar", "map", "camera_frames", "tracked_fraction", "plans"):
    if k not in b: fail("replay report lacks " + k)
try:
    import rosbag
except ImportError:
    print("python3-rosbag missing: waypoint and bag checks skipped"); sys.exit(0)
def plans(path):
    out = []
    with rosbag.Bag(path) as bag:
        for _, m, _ in bag.read_messages(topics=["/cinepilot/plan"]):
            out.append([(p.pose.position.x, p.pose.position.y, p.pose.position.z, p.pose.orientation.z,
                         p.pose.orientation.w) for p in m.poses])
    return out
wa, wb = plans(w + "/run.bag"), plans(w + "/replay.bag")
if len(wa) < 10 or len(wa) != len(wb): fail("%d plan paths recorded vs %d replayed" % (len(wa), len(wb)))
for i, (x, y) in enumerate(zip(wa, wb)):
    if x != y: fail("plan %d: waypoints differ (first: %s vs %s)" % (i, x[:2], y[:2]))
print("replay identical: %d plans (%d waypoints each, bit for bit), %d frames, %d occupied voxels" % (
    len(pa), len(wa[0]), len(ea), a["map"]["occupied_voxels"]))
info = rosbag.Bag(w + "/run.bag").get_type_and_topic_info().topics
want = {"/cinepilot/lidar/points": "sensor_msgs/PointCloud2",
        "/cinepilot/camera/image": "sensor_msgs/Image",
        "/cinepilot/camera/camera_info": "sensor_msgs/CameraInfo",
        "/cinepilot/odometry": "nav_msgs/Odometry", "/cinepilot/plan": "nav_msgs/Path",
        "/cinepilot/actor/pose": "geometry_msgs/PoseStamped", "/cinepilot/actor/forecast": "nav_msgs/Path",
        "/tf": "tf2_msgs/TFMessage", "/tf_static": "tf2_msgs/TFMessage"}
for topic, typ in want.items():
    if topic not in info: fail("bag lacks " + topic)
    if info[topic].msg_type != typ: fail("%s is %s, expected %s" % (topic, info[topic].msg_type, typ))
if info["/cinepilot/lidar/points"].message_count != a["lidar"]["revolutions"]:
    fail("%d point clouds for %d revolutions" % (info["/cinepilot/lidar/points"].message_count, a["lidar"]["revolutions"]))
if not any(t.startswith("/truth/") for t in info): fail("no /truth/ topics in a simulated recording")
print("bag: %d topics with standard types" % len(info))
PY
echo PASS
