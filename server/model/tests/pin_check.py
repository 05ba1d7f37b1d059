"""Loads a URDF with Pinocchio (free-flyer root at the identity) and prints, as JSON,
the whole-body mass, CoM and centroidal inertia at a posture, the placement of named frames,
and how many visual/collision geometries load.

usage: python3 pin_check.py ROBOT.urdf POSTURE.json FRAME [FRAME ...]
POSTURE.json maps joint names to angles (rad); meshes resolve against the URDF's folder.
"""

import json
import math
import os
import sys

try:
    import numpy as np
    import pinocchio as pin
except ImportError as exc:  # the Rust test reports this output as a failure
    sys.exit(f"pin_check.py needs numpy and Pinocchio (pip install pin): {exc}")


def main() -> None:
    urdf, posture_file, frames = sys.argv[1], sys.argv[2], sys.argv[3:]
    with open(posture_file) as f:
        posture = json.load(f)
    # A free-flyer root: with a fixed base Pinocchio folds the root link into the universe and
    # leaves its mass out of the whole-body quantities.
    model = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
    data = model.createData()
    q = pin.neutral(model)
    for name, value in posture.items():
        if not model.existJointName(name):
            sys.exit(f"joint {name} is not in {urdf}")
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 1:
            q[joint.idx_q] = value
        else:  # continuous joint: (cos, sin)
            q[joint.idx_q] = math.cos(value)
            q[joint.idx_q + 1] = math.sin(value)
    com = pin.centerOfMass(model, data, q)
    pin.ccrba(model, data, q, np.zeros(model.nv))
    pin.framesForwardKinematics(model, data, q)
    placements = {}
    for name in frames:
        if not model.existFrame(name):
            sys.exit(f"frame {name} is not in {urdf}")
        m = data.oMf[model.getFrameId(name)]
        placements[name] = {"translation": m.translation.tolist(), "rotation": m.rotation.tolist()}
    folder = os.path.dirname(os.path.abspath(urdf))
    visual = pin.buildGeomFromUrdf(model, urdf, pin.GeometryType.VISUAL, package_dirs=[folder])
    collision = pin.buildGeomFromUrdf(model, urdf, pin.GeometryType.COLLISION, package_dirs=[folder])
    print(json.dumps({
        "nq": model.nq,
        "joint_names": list(model.names)[2:],  # skip universe and the free flyer
        "mass": float(data.mass[0]),
        "com": com.tolist(),
        # Ig is expressed at the CoM in world axes; its lever must be ~0.
        "centroidal_inertia": data.Ig.inertia.tolist(),
        "centroidal_lever": data.Ig.lever.tolist(),
        "frames": placements,
        "visual_geometries": visual.ngeoms,
        "collision_geometries": collision.ngeoms,
    }))


if __name__ == "__main__":
    main()
