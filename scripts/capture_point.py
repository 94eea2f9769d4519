"""How fast a kick the stance foot alone can absorb, by the kick's direction: the
linear-inverted-pendulum capture point (Pratt et al. 2006) of a reference clip's frame,
beside an evaluation's falls after a kick.

At the frame (default: the push frame of the evaluation's pushed conditions, 4 s, when
the kick lands), the soles' contact points span the support polygon (their convex hull)
and the whole-body CoM stands at height z over the floor. A kick of speed v in direction
u (the root's heading frame, as `evaluate --by-kick` bins it) moves the instantaneous
capture point from c + v_CoM / w to c + (v_CoM + v u) / w, w = sqrt(g / z). Without a
step, and with the ankle free to place the centre of pressure anywhere in the polygon,
the robot can stop only while the capture point stays inside: v_crit(u) = w * the
distance from c + v_CoM / w to the polygon's edge along u. It leaves out the hip
strategy (angular momentum), the foot's slip and the time a fall takes to count, so it
is an order of magnitude, not a prediction of falls.

    python scripts/capture_point.py experiments/reference/baseline-m0/motion.npz \
        --results experiments/ressafe/push-kicks-cpu-300/results.json --out /tmp/capture.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ressafe_jax import results
from ressafe_jax.envs.g1.config import PushConfig
from ressafe_jax.evaluation.g1 import KICK_DIRECTIONS, PUSH_CAP, kick_markdown, table_name
from ressafe_jax.robot import constants as C

GRAVITY = 9.81  # m/s^2
CONTACT_HEIGHT = 0.005  # m: a sole point this close to the floor carries weight
PUSH_FRAME = int(round(PushConfig().interval / C.CONTROL_DT))  # the kick's frame, 4 s


def convex_hull(points: np.ndarray) -> np.ndarray:
    """[K, 2] the convex hull of [N, 2] points, counter-clockwise (scipy's: in 2-D its
    vertices come in that order); fewer than three points off one line are refused."""
    try:
        return np.asarray(points, float)[ConvexHull(points).vertices]
    except (QhullError, ValueError):
        raise SystemExit(f"no support polygon: the sole points down, {np.round(points, 3)}, "
                         "span no area (the frame is in flight, or on one edge)") from None


def ray_to_edge(polygon: np.ndarray, start: np.ndarray, direction: np.ndarray) -> float:
    """The distance from `start` along the unit `direction` to the edge of a convex,
    counter-clockwise polygon [K, 2]; 0 when `start` is outside it."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    normals = np.stack([edges[:, 1], -edges[:, 0]], 1)  # outward for counter-clockwise
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    slack = np.einsum("kd,kd->k", normals, polygon - start)  # >= 0 inside, per edge
    if np.any(slack < 0):
        return 0.0
    rate = normals @ direction
    return float(np.min(np.where(rate > 1e-12, slack / np.where(rate > 1e-12, rate, 1), np.inf)))


def frame_support(model: mujoco.MjModel, qpos_clip: np.ndarray, frame: int) -> dict:
    """At `frame` of a clip [T, 36] (50 Hz): the CoM [3] and its velocity [3] (central
    differences), the support polygon (the convex hull of the sole spheres' lowest points
    within CONTACT_HEIGHT of the floor) and the root's heading [2] (its x axis on the
    floor, normalised)."""
    data = mujoco.MjData(model)
    mass = model.body_mass

    def at(k):
        data.qpos[:] = qpos_clip[int(np.clip(k, 0, len(qpos_clip) - 1))]
        mujoco.mj_kinematics(model, data)
        return (mass[:, None] * data.xipos).sum(0) / mass.sum()

    com_velocity = (at(frame + 1) - at(frame - 1)) / (2 * C.CONTROL_DT)
    com = at(frame)
    soles = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g)
             for side in C.FOOT_GEOMS.values() for g in side]
    lowest = data.geom_xpos[soles] - np.outer(model.geom_size[soles, 0], [0.0, 0.0, 1.0])
    down = lowest[lowest[:, 2] < CONTACT_HEIGHT]
    heading = data.xmat[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, C.ROOT_BODY)]
    heading = heading.reshape(3, 3)[:2, 0]
    return {"com": com, "com_velocity": com_velocity, "polygon": convex_hull(down[:, :2]),
            "contacts": int(len(down)), "heading": heading / np.linalg.norm(heading)}


def critical_speeds(support: dict, angles_deg) -> dict:
    """v_crit (m/s) for kicks at each angle (degrees, counter-clockwise from the heading),
    and what it is made of (module docstring)."""
    z = float(support["com"][2])
    omega = np.sqrt(GRAVITY / z)
    start = support["com"][:2] + support["com_velocity"][:2] / omega
    f = support["heading"]
    left = np.array([-f[1], f[0]])
    speeds = {}
    for a in angles_deg:
        u = np.cos(np.radians(a)) * f + np.sin(np.radians(a)) * left
        speeds[float(a)] = omega * ray_to_edge(support["polygon"], start, u)
    return {"com_height_m": z, "omega_per_s": float(omega), "speeds_mps": speeds}


def share_beyond(support: dict, push_cap: float) -> float:
    """The share of the kicks of the pushed conditions (speed U(0, push_cap), direction
    uniform: `envs.g1.randomize.push_velocity`) faster than v_crit of their direction,
    over a 0.5-degree sweep."""
    v = np.array(list(critical_speeds(support, np.arange(0, 360, 0.5))["speeds_mps"].values()))
    return float(np.mean(np.clip(push_cap - v, 0.0, None)) / push_cap)


def markdown(report: dict) -> str:
    """The four kick directions' v_crit and the share of the kicks beyond it."""
    v = report["capture_point"]["speeds_mps"]
    lines = [f"Frame {report['frame']}: {report['contacts']} sole points down, CoM "
             f"{report['capture_point']['com_height_m']:.3f} m high\n",
             "| kick direction | v_crit (m/s) |", "| --- | --- |"]
    lines += [f"| {d} | {v[a]:.3f} |" for d, a in zip(KICK_DIRECTIONS, (0.0, 90.0, 180.0, 270.0))]
    lines += ["", f"Kicks of U(0, {report['push_cap_mps']:g}) m/s beyond the capture point: "
              f"{100 * report['kicks_beyond_capture']:.1f} %"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("clip", type=Path, help="a policy's motion.npz (its first clip)")
    parser.add_argument("--frame", type=int, default=PUSH_FRAME)
    parser.add_argument("--results", type=Path,
                        help="an evaluate results.json: its falls after a kick printed beside")
    parser.add_argument("--push-cap", type=float, default=PUSH_CAP,
                        help=f"the kicks' top speed, m/s (default {PUSH_CAP:g})")
    parser.add_argument("--out", type=Path, help="the report as JSON (and .md beside it)")
    args = parser.parse_args(argv)
    qpos = np.load(args.clip)["qpos"][0]
    model = mujoco.MjModel.from_xml_path(str(C.SCENE_XML))
    support = frame_support(model, qpos, args.frame)
    report = {"clip": str(args.clip), "frame": args.frame, "contacts": support["contacts"],
              "polygon_xy_m": support["polygon"].tolist(), "com_m": support["com"].tolist(),
              "com_velocity_mps": support["com_velocity"].tolist(),
              "capture_point": critical_speeds(support, range(0, 360, 15)),
              "push_cap_mps": args.push_cap,
              "kicks_beyond_capture": share_beyond(support, args.push_cap)}
    print(markdown(report))
    if args.results is not None:  # evaluate's own table of them
        rows = results.read(args.results)["rows"]
        print(kick_markdown([(table_name(r), r) for r in rows]))
    if args.out is not None:
        results.write_json(args.out, report)
        args.out.with_suffix(".md").write_text(markdown(report))
    return report


if __name__ == "__main__":
    main()
