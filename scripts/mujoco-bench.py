"""Times MuJoCo stepping an exported MJCF (`jetcodesign model export --format mjcf`) with contacts
off: the bare-physics yardstick of `jetcodesign bench flight`. Prints one JSON object.

usage: python3 scripts/mujoco-bench.py ROBOT.xml RUN.json

RUN.json: {"duration_s": s, "timestep": s, "reps": n,
           "base_position_m": [x, y, z], "base_quat_wxyz": [w, x, y, z],
           "joint_positions_rad": {name: rad}, "ctrl": {actuator name: value}}
Each repetition restarts from the given state with the given (fixed) controls and steps the whole
duration inside MuJoCo (`mj_step` with `nstep`, so no Python per step), Euler as the MJCF sets it.
"""

import json
import statistics
import sys
import time

try:
    import mujoco
except ImportError as exc:
    sys.exit(f"mujoco-bench.py needs MuJoCo (pip install mujoco): {exc}")

# Steps handed to MuJoCo per call: long enough that the Python call costs nothing per step.
CHUNK = 1000


def lookup(m, kind, name, what):
    i = mujoco.mj_name2id(m, kind, name)
    if i < 0:
        sys.exit(f"{what} {name} is not in the model")
    return i


def start(m, d, run, adr):
    mujoco.mj_resetData(m, d)
    d.qpos[adr:adr + 3] = run["base_position_m"]
    d.qpos[adr + 3:adr + 7] = run["base_quat_wxyz"]
    for name, q in run["joint_positions_rad"].items():
        d.qpos[m.jnt_qposadr[lookup(m, mujoco.mjtObj.mjOBJ_JOINT, name, "joint")]] = q
    for name, u in run["ctrl"].items():
        d.ctrl[lookup(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name, "actuator")] = u


def main() -> None:
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    xml, run_file = sys.argv[1], sys.argv[2]
    with open(run_file) as f:
        run = json.load(f)
    m = mujoco.MjModel.from_xml_path(xml)
    m.opt.timestep = run["timestep"]
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    d = mujoco.MjData(m)
    free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if len(free) != 1:
        sys.exit(f"expected one free joint, found {len(free)}")
    adr = m.jnt_qposadr[free[0]]
    steps = int(round(run["duration_s"] / m.opt.timestep))
    walls = []
    cpus = []
    constrained = 0
    for _ in range(max(1, int(run.get("reps", 1)))):
        start(m, d, run, adr)
        wall, cpu = time.perf_counter(), time.process_time()
        left = steps
        while left > 0:
            n = min(CHUNK, left)
            mujoco.mj_step(m, d, nstep=n)
            constrained += d.nefc > 0
            left -= n
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    print(json.dumps({
        "mujoco_version": mujoco.__version__,
        "steps": steps,
        "timestep_s": float(m.opt.timestep),
        "nv": int(m.nv),
        "wall_s": walls,
        "cpu_s": cpus,
        "median_wall_s": statistics.median(walls),
        "median_step_us": statistics.median(walls) / steps * 1e6,
        "chunks_with_constraints": int(constrained),
    }))


if __name__ == "__main__":
    main()
