"""Evaluates an FLL file with pyfuzzylite at the states given on stdin.

Usage: evaluate_fll.py FILE < states.json, where states.json is {"inputs": [names...],
"states": [[x, ...], ...]}. Prints {"u": [...], "V": [...]}, one value per state.
"""

import json
import sys

import fuzzylite as fl
import numpy as np

engine = fl.FllImporter().from_file(sys.argv[1])
request = json.load(sys.stdin)
states = np.asarray(request["states"], dtype=float)
for i, name in enumerate(request["inputs"]):
    engine.input_variable(name).value = states[:, i]
engine.process()
print(json.dumps({name: np.atleast_1d(engine.output_variable(name).value).tolist() for name in ["u", "V"]}))
