"""Figures of the ROS 2 link: command -> odometry round trip against the native protocol, and the CPU cost
per control period of CDR encoding and decoding.

Round trip: an echo robot in a second process answers every command with a state carrying the commanded
speed (ROS 2: a Twist on cmd_vel -> an Odometry on odom, through the link's checked subscriptions;
native: a Command JSON -> a RobotState JSON). Loopback TCP, one command in flight at a time.
CPU per control period: what the executive encodes (Twist + arm Float64MultiArray) and decodes (Odometry +
JointState + a 2-transform TFMessage) each period, against the native Command / RobotState + ObjectPoses JSON.

Usage: python tools/bench_ros2.py [--n 300]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import time

from namo_bt.transport.spawn import free_port

ARM = (0.1, 0.2, -0.3, 0.0, 0.1, 0.0)


def _ros2_echo(endpoint: str, ready) -> None:
    import zenoh

    from namo_bt.transport.ros2 import convert
    from namo_bt.transport.ros2.node import Ros2Node, session_config
    from namo_bt.transport.ros2.robot_file import load_robot_file

    rf = load_robot_file()
    session = zenoh.open(session_config("peer", listen=[endpoint]))
    node = Ros2Node(session, "echo_robot")
    odom = node.publisher(rf.odom.name, rf.odom.type)

    def on_twist(msg, _att):
        v, w = convert.twist_of(msg)
        odom.publish(convert.odom_msg(rf, time.time(), 0.0, 0.0, 0.0, v, w))

    node.subscription(rf.cmd_vel.name, rf.cmd_vel.type, on_twist)
    ready.set()
    time.sleep(3600)


def _native_echo(endpoint: str, ready) -> None:
    from namo_bt.transport import keys
    from namo_bt.transport.messages import Command, encode_state
    from namo_bt.transport.session import open_session

    session = open_session(listen=[endpoint])
    pub = session.declare_publisher(keys.state_key("namo"))
    seq = [0]

    def on_cmd(sample):
        c = Command.decode(sample.payload.to_bytes())
        seq[0] += 1
        v = 0.5 * (c.left + c.right)
        pub.put(encode_state(seq[0], time.time(), (0.0, 0.0, 0.0), (v, 0.0), (c.left, c.right), (c.left, c.right),
                             (0.0,) * 6, (0.0,) * 6, (0.0,) * 6, (0.0,) * 7, False, False, (), 0))

    session.declare_subscriber(keys.command_key("namo"), on_cmd)
    ready.set()
    time.sleep(3600)


def _round_trips(kind: str, n: int) -> list[float]:
    import threading

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    ctx = mp.get_context("spawn")
    ready = ctx.Event()
    proc = ctx.Process(target=_ros2_echo if kind == "ros2" else _native_echo, args=(endpoint, ready), daemon=True)
    proc.start()
    ready.wait(30)
    out: list[float] = []
    try:
        if kind == "ros2":
            from namo_bt.transport.messages import Command
            from namo_bt.transport.ros2.client import Ros2Client
            from namo_bt.transport.ros2.robot_file import load_robot_file

            client = Ros2Client.connect(endpoint, load_robot_file(), mode="client")
            time.sleep(0.5)

            def send(v: float) -> None:
                client.send_command(Command(v, v))

            def got(v: float) -> bool:
                s = client.latest_state()
                return s is not None and abs(s.velocity[0] - v) < 1e-9
        else:
            from namo_bt.transport import keys
            from namo_bt.transport.messages import Command, RobotState
            from namo_bt.transport.session import open_session

            client = open_session(connect=[endpoint])
            last = {"v": None}
            seen = threading.Event()

            def on_state(sample):
                last["v"] = RobotState.decode(sample.payload.to_bytes()).velocity[0]
                seen.set()

            sub = client.declare_subscriber(keys.state_key("namo"), on_state)
            time.sleep(0.5)
            counter = iter(range(1, 10**9))

            def send(v: float) -> None:
                client.put(keys.command_key("namo"), Command(v, v, None, next(counter), "bench").encode())

            def got(v: float) -> bool:
                return last["v"] is not None and abs(last["v"] - v) < 1e-9
        for i in range(n + 20):
            v = 0.001 * (i % 500 + 1) * (1 if i % 2 else -1)
            t0 = time.perf_counter()
            send(v)
            while not got(v):
                if time.perf_counter() - t0 > 2.0:
                    raise RuntimeError(f"{kind}: no echo within 2 s")
                time.sleep(0)
            if i >= 20:
                out.append(time.perf_counter() - t0)
        if kind == "ros2":
            client.close()
        else:
            sub.undeclare()
            client.close()
    finally:
        proc.terminate()
        proc.join(5)
    return out


def _cpu_per_period(n: int) -> tuple[float, float]:
    """(ROS 2, native) microseconds of encode + decode per control period."""
    from namo_bt.transport.messages import Command, ObjectPoses, RobotState, encode_objects, encode_state
    from namo_bt.transport.ros2 import convert, msgtypes
    from namo_bt.transport.ros2.robot_file import load_robot_file

    rf = load_robot_file()
    odom = msgtypes.encode(rf.odom.type, convert.odom_msg(rf, 1.0, 1.0, 2.0, 0.3, 0.2, 0.1))
    joints = msgtypes.encode(rf.joint_states.type, convert.joint_state_msg(rf, 1.0, ARM, ARM))
    tf = msgtypes.encode("tf2_msgs/msg/TFMessage", convert.tf_msg([("odom", "base_link", 1.0, (1, 2, 0, 0, 0, 0, 1)),
                                                                   ("base_link", "pusher_pad", 1.0, (0.3, 0, 0.5, 0, 0, 0, 1))]))
    t0 = time.perf_counter()
    for _ in range(n):
        msgtypes.encode(rf.cmd_vel.type, convert.twist_msg(rf, 0.2, 0.3, 1.0))
        msgtypes.encode(rf.arm_command.type, convert.arm_command_msg(rf, ARM, 1.0))
        msgtypes.decode(rf.odom.type, odom)
        msgtypes.decode(rf.joint_states.type, joints)
        msgtypes.decode("tf2_msgs/msg/TFMessage", tf)
    ros2 = (time.perf_counter() - t0) / n * 1e6
    state = encode_state(1, 1.0, (1.0, 2.0, 0.3), (0.2, 0.1), (0.2, 0.3), (0.2, 0.3), ARM, ARM, ARM,
                         (1, 2, 0.5, 0, 0, 0, 1), False, False, (), 1)
    objs = encode_objects(1, 1.0, [("o1", (1, 2, 0.25, 0, 0, 0, 1)), ("o2", (3, 2, 0.25, 0, 0, 0, 1))])
    t0 = time.perf_counter()
    for i in range(n):
        Command(0.2, 0.3, ARM, i, "bench").encode()
        RobotState.decode(state)
        ObjectPoses.decode(objs)
    native = (time.perf_counter() - t0) / n * 1e6
    return ros2, native


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300, help="round trips per protocol (default 300)")
    args = ap.parse_args()
    for kind in ("native", "ros2"):
        rt = sorted(_round_trips(kind, args.n))
        p99 = rt[min(len(rt) - 1, int(0.99 * len(rt)))]
        print(f"round trip command -> state, {kind:6}: median {statistics.median(rt) * 1e3:.2f} ms, "
              f"p99 {p99 * 1e3:.2f} ms (n={len(rt)})")
    ros2, native = _cpu_per_period(2000)
    print(f"CPU per control period (encode commands + decode states): ROS 2 CDR {ros2:.0f} us, native JSON {native:.0f} us"
          f" ({ros2 / 20e3 * 100:.2f} % / {native / 20e3 * 100:.2f} % of a 20 ms period)")


if __name__ == "__main__":
    main()
