"""A stand-in ArduSub vehicle written with pymavlink (no code of seadock's):
it listens on a MAVLink URL, sends HEARTBEAT as a submarine (mode MANUAL,
disarmed until an arm command arms it: COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM,
acknowledged as ArduSub does), ATTITUDE and SYS_STATUS five times a second
until --heartbeat-until seconds, and records what the companion computer
sends (HEARTBEAT, MANUAL_CONTROL, VISION_POSITION_ESTIMATE, ODOMETRY,
COMMAND_LONG) with its own clock's times, as JSON on --out. Prints "ready"
once listening.

usage: python3 ardusub_vehicle.py URL --duration S --heartbeat-until S --out FILE
"""

import argparse
import json
import math
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

MANUAL = 19  # ArduSub's MANUAL mode number


def finite(value):
    """NaN (MAVLink's "unknown") as null: JSON has no NaN."""
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, list):
        return [finite(v) for v in value]
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    return value


def main():
    p = argparse.ArgumentParser()
    p.add_argument("url")
    p.add_argument("--duration", type=float, required=True)
    p.add_argument("--heartbeat-until", type=float, required=True)
    p.add_argument("--out", required=True)
    a = p.parse_args()
    m = mavutil.mavlink_connection(a.url, source_system=1, source_component=1,
                                   dialect="ardupilotmega")
    print("ready", flush=True)
    start = time.monotonic()
    seen = []
    next_beat = 0.0
    peer = False
    armed = False
    while (t := time.monotonic() - start) < a.duration:
        if peer and t < a.heartbeat_until and t >= next_beat:
            mode = mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            if armed:
                mode |= mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_SUBMARINE,
                                 mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                 mode, MANUAL,
                                 mavutil.mavlink.MAV_STATE_ACTIVE if armed
                                 else mavutil.mavlink.MAV_STATE_STANDBY)
            m.mav.attitude_send(int(t * 1000), 0.01, -0.02, 1.5, 0.0, 0.0, 0.0)
            m.mav.sys_status_send(0, 0, 0, 0, 15800, -1, -1, 0, 0, 0, 0, 0, 0)
            next_beat = t + 0.2
        msg = m.recv_match(blocking=True, timeout=0.02)
        if msg is None or msg.get_type() == "BAD_DATA":
            continue
        peer = True
        kind = msg.get_type()
        if (kind == "COMMAND_LONG"
                and msg.command == mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM):
            armed = msg.param1 == 1.0
            m.mav.command_ack_send(msg.command, mavutil.mavlink.MAV_RESULT_ACCEPTED)
        if kind in ("HEARTBEAT", "MANUAL_CONTROL", "VISION_POSITION_ESTIMATE",
                    "ODOMETRY", "COMMAND_LONG"):
            fields = finite(msg.to_dict())
            fields["src"] = [msg.get_srcSystem(), msg.get_srcComponent()]
            seen.append({"t": time.monotonic() - start, "type": kind, "fields": fields})
    json.dump(seen, open(a.out, "w"))


if __name__ == "__main__":
    sys.exit(main())
