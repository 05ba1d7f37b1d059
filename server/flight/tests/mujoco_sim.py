"""Runs an exported MJCF open loop in MuJoCo from a given state with fixed controls and prints,
as JSON, the final pose of the free-jointed root body, the joint angles by name, and how often a
joint-limit constraint was active.

usage: python3 mujoco_sim.py ROBOT.xml RUN.json

RUN.json: {"base_position_m": [x, y, z], "base_quat_wxyz": [w, x, y, z],
           "joint_positions_rad": {name: rad}, "ctrl": {actuator name: value},
           "duration_s": s, "integrator": "euler" | "implicitfast" | "implicit" | "rk4",
           "timestep": s (optional; default the MJCF's)}
"""

import json
import sys

try:
    import mujoco
    import numpy as np
except ImportError as exc:  # the Rust test reports this output as a failure
    sys.exit(f"mujoco_sim.py needs numpy and MuJoCo (pip install mujoco): {exc}")

INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}


def lookup(m, kind, name, what):
    i = mujoco.mj_name2id(m, kind, name)
    if i < 0:
        sys.exit(f"{what} {name} is not in the model")
    return i


def main() -> None:
    xml, run_file = sys.argv[1], sys.argv[2]
    with open(run_file) as f:
        run = json.load(f)
    m = mujoco.MjModel.from_xml_path(xml)
    m.opt.integrator = INTEGRATORS[run["integrator"]]
    if "timestep" in run:
        m.opt.timestep = run["timestep"]
    d = mujoco.MjData(m)
    free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if len(free) != 1:
        sys.exit(f"expected one free joint, found {len(free)}")
    adr = m.jnt_qposadr[free[0]]
    d.qpos[adr:adr + 3] = run["base_position_m"]
    d.qpos[adr + 3:adr + 7] = run["base_quat_wxyz"]
    for name, q in run["joint_positions_rad"].items():
        d.qpos[m.jnt_qposadr[lookup(m, mujoco.mjtObj.mjOBJ_JOINT, name, "joint")]] = q
    d.qvel[:] = 0.0
    for name, u in run["ctrl"].items():
        d.ctrl[lookup(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name, "actuator")] = u
    steps = int(round(run["duration_s"] / m.opt.timestep))
    limit_steps = 0
    for _ in range(steps):
        mujoco.mj_step(m, d)
        if d.nefc > 0:
            limit_steps += 1
    if not np.all(np.isfinite(d.qpos)):
        sys.exit("MuJoCo state became non-finite")
    joints = {}
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            joints[mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)] = float(d.qpos[m.jnt_qposadr[j]])
    print(json.dumps({
        "time_s": float(d.time),
        "steps": steps,
        "timestep": float(m.opt.timestep),
        "base_position_m": d.qpos[adr:adr + 3].tolist(),
        "base_quat_wxyz": d.qpos[adr + 3:adr + 7].tolist(),
        "joint_positions_rad": joints,
        "limit_active_steps": limit_steps,
    }))


if __name__ == "__main__":
    main()
