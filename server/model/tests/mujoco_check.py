"""Loads an MJCF with MuJoCo and prints, as JSON, its sizes, options, total mass, joints,
actuators, geom contact masks and, at a posture (free joint at the identity), the whole-body
CoM, centroidal inertia and the world pose of named sites.

usage: python3 mujoco_check.py ROBOT.xml POSTURE.json SITE [SITE ...]
"""

import json
import sys

try:
    import mujoco
    import numpy as np
except ImportError as exc:  # the Rust test reports this output as a failure
    sys.exit(f"mujoco_check.py needs numpy and MuJoCo (pip install mujoco): {exc}")


def name(m, kind, i):
    return mujoco.mj_id2name(m, kind, i)


def main() -> None:
    xml, posture_file, sites = sys.argv[1], sys.argv[2], sys.argv[3:]
    with open(posture_file) as f:
        posture = json.load(f)
    m = mujoco.MjModel.from_xml_path(xml)
    d = mujoco.MjData(m)
    for joint, value in posture.items():
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)
        if j < 0:
            sys.exit(f"joint {joint} is not in {xml}")
        d.qpos[m.jnt_qposadr[j]] = value
    mujoco.mj_forward(m, d)
    com = d.subtree_com[0].copy()
    inertia = np.zeros((3, 3))
    for b in range(1, m.nbody):
        rot = d.ximat[b].reshape(3, 3)
        r = d.xipos[b] - com
        inertia += rot @ np.diag(m.body_inertia[b]) @ rot.T
        inertia += m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    site_poses = {}
    for s in sites:
        i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s)
        if i < 0:
            sys.exit(f"site {s} is not in {xml}")
        site_poses[s] = {"translation": d.site_xpos[i].tolist(), "rotation": d.site_xmat[i].reshape(3, 3).tolist()}
    joints = []
    for j in range(m.njnt):
        joints.append({
            "name": name(m, mujoco.mjtObj.mjOBJ_JOINT, j),
            "type": int(m.jnt_type[j]),
            "limited": bool(m.jnt_limited[j]),
            "range": m.jnt_range[j].tolist(),
            "damping": m.dof_damping[m.jnt_dofadr[j]: m.jnt_dofadr[j] + (6 if m.jnt_type[j] == 0 else 1)].tolist(),
        })
    actuators = []
    for a in range(m.nu):
        actuators.append({
            "name": name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a),
            "target": name(m, mujoco.mjtObj.mjOBJ_SITE if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_SITE
                           else mujoco.mjtObj.mjOBJ_JOINT, m.actuator_trnid[a, 0]),
            "gain": float(m.actuator_gainprm[a, 0]),
            "bias": m.actuator_biasprm[a, :3].tolist(),
            "gear": m.actuator_gear[a].tolist(),
            "ctrlrange": m.actuator_ctrlrange[a].tolist(),
            "ctrllimited": bool(m.actuator_ctrllimited[a]),
        })
    print(json.dumps({
        "nbody": m.nbody, "njnt": m.njnt, "nq": m.nq, "nv": m.nv, "nu": m.nu,
        "nsite": m.nsite, "ngeom": m.ngeom, "nmesh": m.nmesh,
        "timestep": m.opt.timestep, "gravity": m.opt.gravity.tolist(),
        "total_mass": float(m.body_mass.sum()),
        "body_names": [name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(m.nbody)],
        "body_mass": m.body_mass.tolist(),
        "com": com.tolist(),
        "centroidal_inertia": inertia.tolist(),
        "sites": site_poses,
        "joints": joints,
        "actuators": actuators,
        "max_contype": int(m.geom_contype.max()),
        "max_conaffinity": int(m.geom_conaffinity.max()),
    }))


if __name__ == "__main__":
    main()
