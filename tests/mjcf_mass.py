"""Prints the total body mass of an MJCF file as MuJoCo compiles it (used by tests/it/cli_model.rs)."""
import sys

try:
    import mujoco
except ImportError:
    sys.exit("python package 'mujoco' is missing: pip install -r tests/requirements.txt")

model = mujoco.MjModel.from_xml_path(sys.argv[1])
print(repr(float(model.body_mass.sum())))
