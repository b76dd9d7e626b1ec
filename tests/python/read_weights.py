"""Reads a facl weights file the way a NumPy user would and prints what it found as JSON.

usage: read_weights.py FILE LEARNER TRIAL MF_INDEX...
"""
import json
import sys

from safetensors import safe_open
from safetensors.numpy import load_file

path, learner, trial, mf = sys.argv[1], sys.argv[2], int(sys.argv[3]), [int(m) for m in sys.argv[4:]]
tensors = load_file(path)
with safe_open(path, "np") as f:
    schema = json.loads(f.metadata()["schema"])
inputs = schema["learners"][learner]["inputs"]
strides = schema["learners"][learner]["strides"]
actor = tensors[learner + ".actor"]
grid = actor.reshape([schema["trials"]] + [i["mfs"] for i in inputs])
index = sum(m * s for m, s in zip(mf, strides))
print(json.dumps({
    "tensors": {k: [str(v.dtype), list(v.shape)] for k, v in tensors.items()},
    "by_mf_indices": float(grid[(trial, *mf)]),
    "by_strides": float(actor[trial, index]),
}))
