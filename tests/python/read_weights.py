"""Reads a facl weights file the way a NumPy user would; prints what it found as JSON."""
import json
import sys

from safetensors import safe_open
from safetensors.numpy import load_file

path = sys.argv[1]
tensors = load_file(path)
with safe_open(path, "np") as f:
    schema = json.loads(f.metadata()["schema"])
out = {"tensors": {k: [str(v.dtype), list(v.shape)] for k, v in tensors.items()}}
for name, learner in schema["learners"].items():
    shape = [schema["trials"]] + [i["mfs"] for i in learner["inputs"]]
    actor = tensors[name + ".actor"].reshape(shape)
    # The rule index is the dot product of the MF indices with the strides (row-major).
    mf = [i["mfs"] - 1 for i in learner["inputs"]]
    index = sum(m * s for m, s in zip(mf, learner["strides"]))
    out[name] = {"last_rule": float(actor[(0, *mf)]), "flat": float(tensors[name + ".actor"][0, index])}
print(json.dumps(out))
