"""dog-view: a WebSocket client sees the Foxglove server's channels and decodes a scene update, a JointState, the
attitude and the link transforms; the scene and the URDF's frames are where MuJoCo puts them."""

import base64
import json
import time

import numpy as np
import pytest

from dog_common.robots import BIONIC_DOG as robot


def _protobuf_class(schema_b64: str, name: str):
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64)).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def test_websocket_client_gets_the_channels_and_decodes_scene_joint_state_and_attitude():
    import websocket
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    from dog_tools.viewer_node import ViewConfig, ViewerNode
    from test_ros_harness import InProcessDog

    with InProcessDog(nodes=("sim",), probe=False) as dog:  # lockstep with no executor: the sim holds its home pose
        ns = "/" + dog.namespace
        viewer = ViewerNode(ViewConfig(port=0, namespace=ns, scene_hz=20.0, terrain_period_s=0.2), context=dog.context)
        dog.nodes.append(viewer)
        dog.spinner.add_node(viewer)
        ws = websocket.create_connection(f"ws://127.0.0.1:{viewer.port}", subprotocols=["foxglove.sdk.v1"], timeout=5)
        ws.settimeout(0.02)
        channels, got = {}, {}
        subscribed = False
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not {"scene", "terrain", "joint_states", "attitude", "tf"} <= set(got):
            dog.spin(0.02)
            try:
                frame = ws.recv()
            except websocket.WebSocketTimeoutException:
                continue
            if isinstance(frame, str):
                op = json.loads(frame)
                if op["op"] == "advertise":
                    channels.update({c["topic"]: c for c in op["channels"]})
                if not subscribed and {f"{ns}/scene", f"{ns}/joint_states", f"{ns}/attitude"} <= set(channels):
                    by_id = {c["id"]: t for t, c in channels.items()}
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i, "channelId": i} for i in by_id]}))
                    subscribed = True
                continue
            assert frame[0] == 1, "message data"
            topic = {c["id"]: t for t, c in channels.items()}[int.from_bytes(frame[1:5], "little")]
            payload = frame[13:]
            if topic == f"{ns}/scene":
                scene = _protobuf_class(channels[topic]["schema"], "foxglove.SceneUpdate").FromString(payload)
                for entity in scene.entities:
                    got["scene" if entity.id == "dog" else entity.id] = entity
            elif topic == f"{ns}/joint_states":
                ch = channels[topic]
                schema = Schema(id=1, name=ch["schemaName"], encoding=ch["schemaEncoding"], data=ch["schema"].encode())
                got["joint_states"] = DecoderFactory().decoder_for("cdr", schema)(payload)
            elif topic == f"{ns}/attitude":
                got["attitude"] = json.loads(payload)
            elif topic == "/tf":
                got["tf"] = _protobuf_class(channels[topic]["schema"], "foxglove.FrameTransforms").FromString(payload)
        ws.close()
        q_home = dog.sim.physics.joint_positions_rad
        toes = dog.sim.physics.foot_positions_world_m
        torso = dog.sim.physics.torso_position_m
    assert {"scene", "terrain", "joint_states", "attitude", "tf"} <= set(got), f"got only {sorted(got)}"
    for name, encoding, schema in (("scene", "protobuf", "foxglove.SceneUpdate"), ("joint_states", "cdr", "sensor_msgs/msg/JointState"),
                                   ("odom", "cdr", "nav_msgs/msg/Odometry"), ("reward", "cdr", "std_msgs/msg/Float32"),
                                   ("robot_description", "cdr", "std_msgs/msg/String"), ("attitude", "json", None)):
        channel = channels[f"{ns}/{name}"]
        assert channel["encoding"] == encoding and (schema is None or channel["schemaName"] == schema), name
    js = got["joint_states"]
    assert list(js.name) == list(robot.joint_names)
    np.testing.assert_allclose(js.position, q_home, atol=1e-12)
    dog_entity = got["scene"]
    assert dog_entity.frame_id == "odom" and len(dog_entity.cubes) == 1 and len(dog_entity.cylinders) == 12
    cube = dog_entity.cubes[0]
    assert (cube.size.x, cube.size.y, cube.size.z) == pytest.approx((0.8, 0.3, 0.1))
    assert (cube.pose.position.x, cube.pose.position.y, cube.pose.position.z) == pytest.approx(tuple(torso), abs=1e-9)
    radius_toe = robot.geometry.foot_radius_m
    toe_spheres = np.array([[s.pose.position.x, s.pose.position.y, s.pose.position.z] for s in dog_entity.spheres
                            if s.size.x == pytest.approx(2 * radius_toe)])
    assert len(dog_entity.spheres) == 4 + 2 * 12, "a toe sphere per foot and two end caps per capsule"
    gaps_m = np.linalg.norm(toe_spheres[None, :, :] - toes[:, None, :], axis=2).min(axis=1)
    assert np.all(gaps_m < 1e-9), f"no toe sphere where MuJoCo puts each toe: {gaps_m}"
    assert len(got["terrain"].cubes) == 1 and got["terrain"].cubes[0].size.x >= 10.0
    assert got["attitude"]["height_m"] == pytest.approx(torso[2]) and abs(got["attitude"]["roll_rad"]) < 1e-9
    # /tf poses every link of the URDF on robot_description: chained from odom, the toe frames are MuJoCo's toes.
    import io

    import mujoco
    import yourdfpy

    from sim_bridge.urdf import robot_description

    tf = {t.child_frame_id: t for t in got["tf"].transforms}
    links = yourdfpy.URDF.load(io.StringIO(robot_description()), load_meshes=False, build_collision_scene_graph=False).link_map
    assert set(tf) == set(links)

    def in_odom(frame):
        if frame == "odom":
            return np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
        t = tf[frame]
        origin, rotation = in_odom(t.parent_frame_id)
        offset, combined = np.zeros(3), np.zeros(4)
        mujoco.mju_rotVecQuat(offset, [t.translation.x, t.translation.y, t.translation.z], rotation)
        mujoco.mju_mulQuat(combined, rotation, [t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z])
        return origin + offset, combined

    chained = np.array([in_odom(f"{leg}_toe")[0] for leg in robot.leg_names])
    np.testing.assert_allclose(chained, toes, atol=1e-9)


def test_bad_viewer_settings_are_refused():
    from dog_tools.viewer_node import ViewConfig, main

    with pytest.raises(ValueError, match="port"):
        ViewConfig(port=70000)
    assert main(["--scene-hz", "0"]) == 2


def test_the_layout_file_shows_the_viewers_channels():
    from pathlib import Path

    layout = json.loads((Path(__file__).resolve().parents[1] / "foxglove" / "bionic_dog_layout.json").read_text())
    panels = layout["configById"]
    assert panels["3D!dog"]["topics"]["/dog/scene"]["visible"]
    urdf = panels["3D!dog"]["layers"]["urdf"]
    assert urdf["layerId"] == "foxglove.Urdf" and urdf["sourceType"] == "topic" and urdf["topic"] == "/dog/robot_description"
    paths = {p["value"] for key, panel in panels.items() if key.startswith("Plot!") for p in panel["paths"]}
    assert {"/dog/reward.data", "/dog/attitude.roll_rad", "/dog/attitude.pitch_rad", "/dog/odom.twist.twist.linear.x"} <= paths

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels), "every panel is placed once"
    from dog_tools.viewer_node import ATTITUDE_SCHEMA

    assert {p.split(".", 1)[1] for p in paths if p.startswith("/dog/attitude.")} <= set(ATTITUDE_SCHEMA["properties"])


def test_the_attitudes_speed_is_the_torsos_forward_speed_and_joints_go_by_name():
    """The odometry's twist is in the torso frame: heading +y at 0.8 m/s forward shows 0.8, not 0.8·cos(yaw). Joint
    states in another order pose the scene by name; one with a NaN angle is refused, not drawn."""
    import math

    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from dog_tools.viewer_node import ViewConfig, ViewerNode
    from test_ros_harness import InProcessDog

    class Log:
        def __init__(self):
            self.rows = []

        def log(self, row, log_time=None):
            self.rows.append(row)

    with InProcessDog(nodes=(), probe=False) as dog:
        viewer = ViewerNode(ViewConfig(port=0, namespace="/" + dog.namespace), context=dog.context)
        try:
            viewer.attitude_channel = log = Log()
            odom = Odometry()
            odom.pose.pose.position.z = 0.7
            odom.pose.pose.orientation.w, odom.pose.pose.orientation.z = math.cos(math.pi / 4), math.sin(math.pi / 4)
            odom.twist.twist.linear.x = 0.8
            _, _, home = robot.joint_limits_and_home()
            angles = home + np.linspace(0.0, 0.11, 12)
            order = list(reversed(range(12)))
            joints = JointState(name=[robot.joint_names[i] for i in order], position=[float(angles[i]) for i in order])
            on = {s.topic_name.rsplit("/", 1)[1]: s.callback for s in viewer.subscriptions}
            on["odom"](serialize_message(odom))
            on["joint_states"](serialize_message(joints))
            viewer.send_scene(terrain=False)
            assert log.rows[-1]["forward_speed_mps"] == pytest.approx(0.8) and log.rows[-1]["yaw_rad"] == pytest.approx(math.pi / 2)
            np.testing.assert_allclose(viewer.scene.data.qpos[7:], angles, atol=1e-12)
            joints.position[3] = float("nan")
            assert on["joint_states"](serialize_message(joints)) is False, "a joint state with a NaN angle is refused"
            viewer.send_scene(terrain=False)
            np.testing.assert_allclose(viewer.scene.data.qpos[7:], angles, atol=1e-12)
            assert viewer.guard.by_reason(f"/{dog.namespace}/joint_states") == {"non_finite": 1}
        finally:
            viewer.destroy_node()
