"""Independent NumPy reimplementation of the lab's jet network and EKF (test helper).

Reads the PyTorch checkpoint with the standard library only (zipfile + pickle with a custom
Unpickler that stubs torch's classes and persistent storages; no torch), then prints JSON:

- "rates": [[thrust_n, throttle_pct, rate_n_per_s], ...] on a grid of inputs;
- "sequence": one jet stepped at 1 ms through a throttle profile from rest at 50 N:
  [[throttle_pct, nn_thrust, nn_rate, ekf_thrust, ekf_rate], ...] after every step.

Usage: python3 lab_jet_reference.py CHECKPOINT
"""

import io
import json
import pickle
import sys
import zipfile

import numpy as np

# The MPC's polynomial jet (lab-mpc-reference §4.1), the EKF's process model.
C = [-0.464730485, -8.13171858, -6.19539230, 0.661113140, 1.67673231, -0.483287064,
     8.77996617, -1.01096376, -0.586442286, 0.519093322, -0.423782666, -1.45705257,
     -0.00783052261]
T_MEAN, T_STD, U_MEAN, U_STD = 108.309, 65.793, 47.333, 31.483
DT = 0.001


class _Storage:
    def __init__(self, key, dtype):
        self.key, self.dtype = key, dtype


class _Unpickler(pickle.Unpickler):
    def find_class(self, module, name):
        if (module, name) == ("collections", "OrderedDict"):
            import collections
            return collections.OrderedDict
        if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
            return lambda storage, offset, shape, stride, *rest: (storage, offset, shape, stride)
        if module == "torch" and name.endswith("Storage"):
            return name
        raise pickle.UnpicklingError(f"unexpected global {module}.{name}")

    def persistent_load(self, pid):
        kind, dtype, key, _location, _numel = pid
        assert kind == "storage"
        return _Storage(key, dtype)


def load(path):
    z = zipfile.ZipFile(path)
    pkl = next(n for n in z.namelist() if n.endswith("data.pkl"))
    root = pkl[: -len("data.pkl")]
    obj = _Unpickler(io.BytesIO(z.read(pkl))).load()
    tensors = {}
    for name, (storage, offset, shape, stride) in obj["model_state_dict"].items():
        assert storage.dtype == "FloatStorage"
        raw = np.frombuffer(z.read(f"{root}data/{storage.key}"), dtype="<f4")
        n = int(np.prod(shape))
        tensors[name] = raw[offset: offset + n].astype(np.float64).reshape(shape)
    return tensors, obj["metadata"]


class Net:
    def __init__(self, tensors, meta):
        self.w = tensors["lstm.weight_ih_l0"]
        self.b = tensors["lstm.bias_ih_l0"] + tensors["lstm.bias_hh_l0"]
        self.fc_w = tensors["fc.weight"][0]
        self.fc_b = tensors["fc.bias"][0]
        self.meta = meta

    def rate(self, thrust, throttle):
        m = self.meta
        x = np.array([(thrust - m["thrust_mean"]) / m["thrust_std"],
                      (throttle - m["throttle_mean"]) / m["throttle_std"]])
        gates = self.w @ x + self.b
        h = 80
        sig = lambda z: 1.0 / (1.0 + np.exp(-z))
        i, g, o = sig(gates[:h]), np.tanh(gates[2 * h: 3 * h]), sig(gates[3 * h:])
        # Zero initial cell state: c = i * g, so the forget gate drops out.
        hidden = o * np.tanh(i * g)
        return m["thrust_std"] * (self.fc_w @ hidden + self.fc_b)


def v_of(throttle):
    u = (throttle - U_MEAN) / U_STD
    return u + C[12] * u * u


def accel_and_partials(thrust, rate, v):
    tb, rb = (thrust - T_MEAN) / T_STD, rate / T_STD
    f = C[0] + C[1] * tb + C[2] * rb + C[3] * tb * rb + C[4] * tb ** 2 + C[5] * rb ** 2
    g = C[6] + C[7] * tb + C[8] * rb + C[9] * tb * rb + C[10] * tb ** 2 + C[11] * rb ** 2
    # d/dT and d/dṪ of σ_T (f + g v): the σ_T cancels against the standardisation.
    dt_ = (C[1] + C[3] * rb + 2 * C[4] * tb) + v * (C[7] + C[9] * rb + 2 * C[10] * tb)
    dr_ = (C[2] + C[3] * tb + 2 * C[5] * rb) + v * (C[8] + C[9] * tb + 2 * C[11] * rb)
    return T_STD * (f + g * v), dt_, dr_


def ekf_step(x, p, v, z):
    acc, _, _ = accel_and_partials(x[0], x[1], v)
    rate = x[1] + DT * acc
    pred = np.array([x[0] + DT * rate, rate])
    _, ht, hr = accel_and_partials(pred[0], pred[1], v)
    f = np.array([[1 + DT * DT * ht, DT * (1 + DT * hr)], [DT * ht, 1 + DT * hr]])
    pm = f @ p @ f.T + 0.1 * np.eye(2)
    k = pm @ np.linalg.inv(pm + 0.5 * np.eye(2))
    return pred + k @ (z - pred), (np.eye(2) - k) @ pm


def main():
    net = Net(*load(sys.argv[1]))
    rates = [[t, u, net.rate(t, u)] for t in (0.0, 13.0, 60.0, 110.0, 174.0, 222.0, 260.0)
             for u in (0.0, 25.0, 50.0, 77.0, 100.0)]
    # Throttle profile: hold, big step up, small steps, step down.
    profile = [40.0] * 300 + [95.0] * 1500 + [77.0] * 700 + [78.0] * 300 + [10.0] * 1200
    nn_t = 50.0
    x, p = np.array([50.0, 0.0]), 0.1 * np.eye(2)
    seq = []
    for u in profile:
        r = net.rate(nn_t, u)
        nn_t += DT * r
        x, p = ekf_step(x, p, v_of(u), np.array([nn_t, r]))
        seq.append([u, nn_t, r, x[0], x[1]])
    json.dump({"rates": rates, "sequence": seq}, sys.stdout)


if __name__ == "__main__":
    main()
