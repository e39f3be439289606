"""dog-report --bag: the paper's gait figures (displacement, height, foot trajectory, roll/pitch) from a recorded bag."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dog_common import strict_json
from dog_common.attitude import quat_to_rpy
from dog_common.flags import add_dataclass_flags
from dog_common.robots import BIONIC_DOG as robot
from dog_tools.bag import BagError, BagReader
from dog_tools.scene import joint_positions, odometry_pose

from .figures import LEG, foot_relative, save_figure
from .metrics import gait_metrics

CONTACT_MARGIN_M = 0.005
"""A toe counts as on the ground when its centre is at most this far above its radius (the bag holds no contacts)."""


@dataclass(frozen=True)
class BagReportConfig:
    """Settings of dog-report --bag."""

    bag: str = ""
    """Bag folder (or .mcap file) recorded by dog-record."""
    namespace: str = "/dog"
    """Namespace of the dog's topics in the bag."""
    episode: int = -1
    """Episode to draw, counted from 0 in the bag (the sim's time starts again at each episode); -1 = the longest."""
    out: str = ""
    """Folder for the figures and summary (default: BAG/report)."""


def _stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _warn(text: str) -> None:
    print(f"dog-report: warning: {text}", file=sys.stderr)


def episodes_from_bag(bag, namespace: str = "/dog", warn=_warn) -> list[dict]:
    """Each episode in the bag: sim times with both a torso pose and joint angles (matched by joint name), and whether
    it ended in a fall. Damage to the bag and unusable messages (NaN, joints missing) are skipped and `warn`ed about."""
    ns = namespace.rstrip("/")
    odom, joints, terms = f"{ns}/odom", f"{ns}/joint_states", f"{ns}/reward_terms"
    streams: dict[str, list[dict]] = {odom: [], joints: [], terms: []}
    last: dict[str, int] = {}
    reader = BagReader(bag)
    refused: dict[str, list] = {}
    """topic → [count, first reason] of the messages skipped."""
    for topic, _, msg in reader.decoded(list(streams)):
        try:
            if topic == terms:
                stamp, value = int(msg.layout.data_offset), len(msg.data) > 5 and msg.data[5] > 0.5  # tag: the period's step
            elif topic == odom:
                position, orientation = odometry_pose(msg)
                stamp, value = _stamp_ns(msg.header), position + orientation
            else:
                stamp, value = _stamp_ns(msg.header), tuple(float(v) for v in joint_positions(msg.name, msg.position))
        except ValueError as exc:
            refused.setdefault(topic, [0, str(exc)])[0] += 1
            continue
        if topic not in last or stamp < last[topic]:
            streams[topic].append({})  # a new episode: the sim's clock started again
        last[topic] = stamp
        streams[topic][-1][stamp] = value
    if reader.report():
        warn(f"{bag}: {reader.report()}")
    if reader.undecodable:
        warn(f"{bag}: {reader.undecodable} messages that do not decode skipped")
    for topic, (count, why) in refused.items():
        warn(f"{count} messages on {topic} skipped (the first: {why})")
    episodes = []
    for i, (poses, angles) in enumerate(zip(streams[odom], streams[joints])):
        stamps = sorted(set(poses) & set(angles))
        fell = i < len(streams[terms]) and any(streams[terms][i].values())
        if stamps:
            episodes.append({"stamps_ns": stamps, "poses": poses, "joints": angles, "fell": bool(fell)})
    if not episodes:
        raise BagError(f"{bag}: no {odom} with matching {joints} (was the dog recorded?)")
    return episodes


def recording(episode: dict) -> dict[str, np.ndarray]:
    """The episode as the env's GaitRecorder arrays: time, torso, rpy, feet and hips from MuJoCo's kinematics."""
    import mujoco

    from sim_bridge.physics import DogPhysics

    physics = DogPhysics()
    rows = {"time_s": [], "torso_m": [], "rpy_rad": [], "feet_m": [], "hips_m": [], "contacts": []}
    for stamp in episode["stamps_ns"]:
        pose, q = episode["poses"][stamp], episode["joints"][stamp]
        if len(q) != robot.num_joints:
            continue
        physics.data.qpos[:7], physics.data.qpos[7:] = pose, q
        mujoco.mj_kinematics(physics.model, physics.data)
        feet = physics.foot_positions_world_m
        rows["time_s"].append(stamp / 1e9)
        rows["torso_m"].append(pose[:3])
        rows["rpy_rad"].append(quat_to_rpy(*pose[3:]))
        rows["feet_m"].append(feet)
        rows["hips_m"].append(physics.hip_positions_world_m)
        rows["contacts"].append(feet[:, 2] <= robot.geometry.foot_radius_m + CONTACT_MARGIN_M)
    return {"time_s": np.asarray(rows["time_s"]), "torso_m": np.asarray(rows["torso_m"]).reshape(-1, 3),
            "rpy_rad": np.asarray(rows["rpy_rad"]).reshape(-1, 3), "feet_m": np.asarray(rows["feet_m"]).reshape(-1, 4, 3),
            "hips_m": np.asarray(rows["hips_m"]).reshape(-1, 4, 3),
            "contacts": np.asarray(rows["contacts"], dtype=bool).reshape(-1, 4)}


def bag_figures(rec: dict, out: Path, label: str) -> list[Path]:
    """displacement.png, height.png, foot_trajectory.png and attitude.png of one recorded episode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    t = rec["time_s"]
    paths = []
    for name, title, ylabel, values in (
        ("displacement.png", "Forward displacement", "x (m)", rec["torso_m"][:, 0] - rec["torso_m"][0, 0]),
        ("height.png", "Torso height", "z (m)", rec["torso_m"][:, 2]),
    ):
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(t, values, label=label)
        if name == "height.png":
            ax.axhline(robot.geometry.home_torso_height_m, color="k", lw=0.6, ls=":", label="home height")
        ax.set(xlabel="sim time (s)", ylabel=ylabel, title=title)
        ax.legend()
        paths.append(out / name)
        save_figure(plt, paths[-1], fig)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    x, z = foot_relative(rec, LEG)
    ax.plot(x, z, lw=0.8, label=label)
    ax.set(xlabel="toe x relative to hip (m)", ylabel="toe height (m)", title=f"Foot trajectory ({robot.leg_names[LEG]} leg, x–z)")
    ax.legend()
    paths.append(out / "foot_trajectory.png")
    save_figure(plt, paths[-1], fig)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, rec["rpy_rad"][:, 0], label="roll")
    ax.plot(t, rec["rpy_rad"][:, 1], label="pitch")
    ax.set(xlabel="sim time (s)", ylabel="angle (rad)", title=f"Roll and pitch ({label})")
    ax.legend()
    paths.append(out / "attitude.png")
    save_figure(plt, paths[-1], fig)
    return paths


def bag_report(config: BagReportConfig) -> Path:
    """Write the gait figures, summary.md and summary.json of one episode of a bag; returns the folder."""
    bag = Path(config.bag)
    episodes = episodes_from_bag(bag, config.namespace)
    if config.episode >= len(episodes) or config.episode < -1:
        raise BagError(f"{bag}: episode {config.episode} asked for, the bag holds {len(episodes)} (0..{len(episodes) - 1})")
    index = config.episode if config.episode >= 0 else int(np.argmax([len(e["stamps_ns"]) for e in episodes]))
    episode = episodes[index]
    rec = recording(episode)
    if len(rec["time_s"]) < 2:
        raise BagError(f"{bag}: episode {index} has fewer than two samples")
    out = Path(config.out) if config.out else (bag if bag.is_dir() else bag.parent) / "report"
    out.mkdir(parents=True, exist_ok=True)
    bag_figures(rec, out, f"{bag.name}, episode {index}")
    gait = gait_metrics(rec, episode["fell"]).as_dict()
    summary = {"bag": str(bag), "episode": index, "episodes_in_bag": len(episodes), "samples": len(rec["time_s"]),
               "sim_time_s": [float(rec["time_s"][0]), float(rec["time_s"][-1])], "gait": gait,
               "contacts": f"estimated: toe centre within {CONTACT_MARGIN_M} m of its radius above the ground"}
    (out / "summary.json").write_text(strict_json.dumps(summary, indent=1) + "\n")
    rows = [("duration (s)", gait["duration_s"]), ("distance (m)", gait["distance_m"]),
            ("forward speed (m/s)", gait["forward_speed_mps"]), ("torso height (m)", gait["height_mean_m"]),
            ("|roll| p95 (rad)", gait["roll_p95_rad"]), ("|pitch| p95 (rad)", gait["pitch_p95_rad"]),
            ("stride, lift-off to touchdown (m)", gait["stride_length_m"]), ("foot clearance (m)", gait["foot_clearance_m"])]
    lines = [f"# Recorded run: `{bag}`, episode {index} of {len(episodes)}", "",
             f"{len(rec['time_s'])} samples from {rec['time_s'][0]:.3f} to {rec['time_s'][-1]:.3f} s sim time; "
             f"fell: {'yes' if episode['fell'] else 'no'}. Foot contacts are estimated from the toe height.", "",
             "| quantity | value |", "|---|---|"] + [f"| {a} | {b:.3f} |" for a, b in rows]
    lines += ["", "Figures: displacement.png, height.png, foot_trajectory.png, attitude.png."]
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dog-report --bag", description=__doc__)
    add_dataclass_flags(parser, BagReportConfig)
    args = parser.parse_args(argv)
    config = BagReportConfig(**{f.name: getattr(args, f.name) for f in dataclasses.fields(BagReportConfig)})
    try:
        out = bag_report(config)
    except (BagError, OSError) as exc:
        print(f"dog-report: {exc}", file=sys.stderr)
        return 2
    print((out / "summary.md").read_text())
    print(f"figures in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
