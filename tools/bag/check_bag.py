#!/usr/bin/python3
"""Checks a cinepilot bag with ROS's own Python reader (python3-rosbag), independently of
the C++ code that wrote it: topics, message types, counts, frames, PointCloud2 fields, image
formats, the meta JSON and the TF tree.

  /usr/bin/python3 tools/bag/check_bag.py BAG [--expect TOPIC=COUNT ...] [--write-with EXE ARGS...]

--write-with runs `EXE ARGS... BAG` first (tests/record's sample writer), so one ctest entry
writes and checks. Exit 0 when every check passes, 1 with one line per failed check.
"""
import argparse
import json
import subprocess
import sys

import numpy as np
import rosbag

TYPES = {
    "/cinepilot/meta": "std_msgs/String",
    "/cinepilot/lidar/points": "sensor_msgs/PointCloud2",
    "/cinepilot/lidar/packets": "std_msgs/UInt8MultiArray",
    "/cinepilot/camera/image": "sensor_msgs/Image",
    "/cinepilot/camera/image/compressed": "sensor_msgs/CompressedImage",
    "/cinepilot/camera/camera_info": "sensor_msgs/CameraInfo",
    "/cinepilot/odometry": "nav_msgs/Odometry",
    "/cinepilot/vehicle/state": "std_msgs/Float64MultiArray",
    "/cinepilot/exact_stamps": "std_msgs/Float64MultiArray",
    "/cinepilot/gimbal": "geometry_msgs/Vector3Stamped",
    "/cinepilot/gimbal/command": "geometry_msgs/Vector3Stamped",
    "/cinepilot/map/occupied": "sensor_msgs/PointCloud2",
    "/cinepilot/plan": "nav_msgs/Path",
    "/cinepilot/actor/pose": "geometry_msgs/PoseStamped",
    "/cinepilot/actor/forecast": "nav_msgs/Path",
    "/cinepilot/setpoint": "nav_msgs/Odometry",
    "/cinepilot/track/box": "geometry_msgs/PolygonStamped",
    "/tf": "tf2_msgs/TFMessage",
    "/tf_static": "tf2_msgs/TFMessage",
    "/truth/actor/pose": "geometry_msgs/PoseStamped",
    "/truth/vehicle/odometry": "nav_msgs/Odometry",
    "/truth/camera/box": "std_msgs/Float64MultiArray",
}
FRAMES = {
    "/cinepilot/lidar/points": "lidar",
    "/cinepilot/camera/image": "camera",
    "/cinepilot/camera/image/compressed": "camera",
    "/cinepilot/camera/camera_info": "camera",
    "/cinepilot/odometry": "world",
    "/cinepilot/map/occupied": "world",
    "/cinepilot/plan": "world",
    "/cinepilot/actor/pose": "world",
    "/cinepilot/actor/forecast": "world",
    "/cinepilot/track/box": "camera",
    "/cinepilot/gimbal": "base_link",
}
CLOUD_FIELDS = {"x": 7, "y": 7, "z": 7, "intensity": 7, "time": 7, "ring": 4, "is_hit": 2}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bag")
    ap.add_argument("--expect", action="append", default=[], help="TOPIC=COUNT")
    ap.add_argument("--write-with", nargs=argparse.REMAINDER, default=None)
    args = ap.parse_args()
    if args.write_with:
        subprocess.run(args.write_with + [args.bag], check=True)

    errors = []
    bag = rosbag.Bag(args.bag)
    info = bag.get_type_and_topic_info()
    topics = info.topics
    for spec in args.expect:
        topic, count = spec.rsplit("=", 1)
        got = topics[topic].message_count if topic in topics else 0
        if got != int(count):
            errors.append("%s: %d messages, expected %s" % (topic, got, count))
    for topic, t in topics.items():
        if topic in TYPES and t.msg_type != TYPES[topic]:
            errors.append("%s: type %s, expected %s" % (topic, t.msg_type, TYPES[topic]))
        if topic not in TYPES:
            errors.append("%s: unexpected topic (%s)" % (topic, t.msg_type))

    meta = None
    epoch_ns = None
    tf_pairs = set()
    static_pairs = set()
    image_formats = set()
    for topic, msg, t in bag.read_messages():
        if topic in FRAMES and msg.header.frame_id != FRAMES[topic]:
            errors.append("%s: frame_id %r, expected %r" % (topic, msg.header.frame_id, FRAMES[topic]))
        if topic == "/cinepilot/meta":
            meta = json.loads(msg.data)
            epoch_ns = meta.get("epoch_offset_ns")
        elif topic == "/cinepilot/lidar/points":
            fields = {f.name: f.datatype for f in msg.fields}
            for name, dt in fields.items():
                if CLOUD_FIELDS.get(name) != dt:
                    errors.append("lidar points: field %s datatype %d" % (name, dt))
            if len(msg.data) != msg.row_step * msg.height or msg.row_step != msg.point_step * msg.width:
                errors.append("lidar points: data size does not match width/step")
            if "time" in fields:
                off = [f.offset for f in msg.fields if f.name == "time"][0]
                raw = np.frombuffer(bytes(msg.data), np.uint8).reshape(-1, msg.point_step)
                times = raw[:, off:off + 4].copy().view("<f4").ravel()
                if len(times) and times.min() < 0:
                    errors.append("lidar points: negative per-point time")
        elif topic == "/cinepilot/camera/image/compressed":
            image_formats.add(msg.format)
            import cv2
            img = cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_COLOR)
            if img is None:
                errors.append("camera image at %s does not decode" % t)
        elif topic == "/cinepilot/camera/image":
            image_formats.add("raw")
            if msg.encoding != "bgr8" or msg.step != 3 * msg.width or len(msg.data) != msg.step * msg.height:
                errors.append("raw camera image at %s: encoding %r, %dx%d, step %d, %d bytes" % (
                    t, msg.encoding, msg.width, msg.height, msg.step, len(msg.data)))
        elif topic == "/tf":
            for tr in msg.transforms:
                tf_pairs.add((tr.header.frame_id, tr.child_frame_id))
        elif topic == "/tf_static":
            for tr in msg.transforms:
                static_pairs.add((tr.header.frame_id, tr.child_frame_id))
        elif topic == "/cinepilot/vehicle/state" and len(msg.data) != 17:
            errors.append("vehicle/state: %d values, expected 17" % len(msg.data))
        elif topic == "/cinepilot/setpoint" and msg.child_frame_id not in ("setpoint", "setpoint_hold"):
            errors.append("setpoint: child_frame_id %r" % msg.child_frame_id)
        elif topic == "/cinepilot/track/box" and len(msg.polygon.points) not in (0, 4):
            errors.append("track box: %d corners" % len(msg.polygon.points))
    if meta is None:
        errors.append("no /cinepilot/meta")
    elif meta.get("format") != "cinepilot-bag" or not isinstance(epoch_ns, int):
        errors.append("meta JSON lacks format/epoch_offset_ns: %r" % meta)
    elif image_formats and meta.get("image_format") not in image_formats:
        errors.append("meta image_format %r, images %r" % (meta.get("image_format"), sorted(image_formats)))
    if "/tf" in topics and tf_pairs != {("world", "base_link"), ("base_link", "gimbal")}:
        errors.append("/tf pairs %r" % sorted(tf_pairs))
    if static_pairs != {("base_link", "lidar"), ("gimbal", "camera")}:
        errors.append("/tf_static pairs %r" % sorted(static_pairs))
    if image_formats - {"jpeg", "png", "raw"} or len(image_formats) > 1:
        errors.append("image formats %r" % sorted(image_formats))
    if epoch_ns is not None and bag.get_message_count() > 0:
        start_ns = int(round(bag.get_start_time() * 1e9))
        if abs(start_ns - epoch_ns) > 1000:  # meta is stamped at pipeline time 0
            errors.append("bag starts at %d ns, meta epoch %d ns" % (start_ns, epoch_ns))
    bag.close()
    for e in errors:
        print("check_bag: " + e)
    print("check_bag: %s, %d topics, %d messages: %s" % (
        args.bag, len(topics), sum(t.message_count for t in topics.values()),
        "OK" if not errors else "%d problems" % len(errors)))
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
