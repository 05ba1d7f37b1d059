"""Reference values from Pinocchio (pip package `pin`) for the jc-dynamics cross-check.

Reads one JSON request on stdin:
  {"urdf": path, "joint_names": [...our configuration order...], "frames": [...],
   "dt": float, "cases": [{"q": [...], "v": [...], "a": [...], "tau": [...], "fext": [[6] per body]}]}
(fext: wrench [force; torque] on each body in its own frame; body 0 = base, body k+1 = joint k).
(q, v in jc-dynamics order: free flyer [p, quat xyzw] then joints in joint_names order).
Prints one JSON object with, per case, every quantity mapped back to that order.
Exits non-zero with a message on stderr when pinocchio cannot be imported.
"""

import json
import sys

try:
    import numpy as np
    import pinocchio as pin
except ImportError as exc:  # the Rust test turns this into a clear failure
    sys.stderr.write(f"pinocchio_reference.py: cannot import pinocchio/numpy ({exc}); install the pip package 'pin'\n")
    sys.exit(3)


def main():
    req = json.load(sys.stdin)
    model = pin.buildModelFromUrdf(req["urdf"], pin.JointModelFreeFlyer())
    data = model.createData()
    names = req["joint_names"]
    qidx, vidx = [], []
    for name in names:
        if not model.existJointName(name):
            raise SystemExit(f"joint {name} not in the Pinocchio model")
        joint = model.joints[model.getJointId(name)]
        if joint.nq != 1 or joint.nv != 1:
            raise SystemExit(f"joint {name} has nq={joint.nq}, nv={joint.nv} in Pinocchio")
        qidx.append(joint.idx_q)
        vidx.append(joint.idx_v)
    if model.nv != 6 + len(names):
        raise SystemExit(f"Pinocchio nv {model.nv} != 6 + {len(names)}")
    vperm = np.array(list(range(6)) + vidx)  # our index -> Pinocchio index

    def pin_q(q):
        out = np.zeros(model.nq)
        out[:7] = q[:7]
        out[qidx] = q[7:]
        return out

    def pin_v(v):
        out = np.zeros(model.nv)
        out[vperm] = v
        return out

    def our_q(qp):
        return np.concatenate([qp[:7], qp[qidx]])

    frame_ids = []
    for f in req["frames"]:
        if not model.existFrame(f):
            raise SystemExit(f"frame {f} not in the Pinocchio model")
        frame_ids.append(model.getFrameId(f))

    results = []
    for case in req["cases"]:
        q = pin_q(np.array(case["q"]))
        v = pin_v(np.array(case["v"]))
        a = pin_v(np.array(case["a"]))
        tau = pin_v(np.array(case["tau"]))
        out = {}
        m = pin.crba(model, data, q)
        m = np.triu(m) + np.triu(m, 1).T  # Pinocchio fills the upper triangle only
        out["mass_matrix"] = m[np.ix_(vperm, vperm)].tolist()
        out["com"] = pin.centerOfMass(model, data, q).tolist()
        out["com_jacobian"] = pin.jacobianCenterOfMass(model, data, q)[:, vperm].tolist()
        ag = pin.ccrba(model, data, q, v)
        out["centroidal_matrix"] = np.array(ag)[:, vperm].tolist()
        out["centroidal_momentum"] = np.array(data.hg.vector).tolist()
        out["centroidal_inertia"] = np.array(data.Ig.inertia).tolist()
        out["rnea"] = np.array(pin.rnea(model, data, q, v, a))[vperm].tolist()
        out["aba"] = np.array(pin.aba(model, data, q, v, tau))[vperm].tolist()
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        body_joints = [model.getJointId("root_joint")] + [model.getJointId(n) for n in names]
        for jid, w in zip(body_joints, case["fext"]):
            fext[jid] = pin.Force(np.array(w))
        out["aba_fext"] = np.array(pin.aba(model, data, q, v, tau, fext))[vperm].tolist()
        out["integrate"] = our_q(pin.integrate(model, q, v * req["dt"])).tolist()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        frames = []
        for fid in frame_ids:
            placement = data.oMf[fid]
            frames.append({
                "rotation": np.array(placement.rotation).tolist(),
                "translation": np.array(placement.translation).tolist(),
                "jacobian_lwa": pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:, vperm].tolist(),
                "jacobian_local": pin.getFrameJacobian(model, data, fid, pin.LOCAL)[:, vperm].tolist(),
            })
        out["frames"] = frames
        results.append(out)
    json.dump({"pinocchio_version": pin.__version__, "cases": results}, sys.stdout)


if __name__ == "__main__":
    main()
