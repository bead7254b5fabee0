"""A stand-in for Triton's triton_python_backend_utils, for testing
docs/triton/framescope-oracle/1/model.py outside Triton: just the names the
model uses, with the behaviour Triton's Python backend documents (a Tensor
holds a name and a numpy array; BYTES tensors are numpy object arrays of
bytes; an InferenceResponse holds output tensors and parameters)."""

import numpy as np


class Tensor:
    def __init__(self, name, array):
        if not isinstance(array, np.ndarray):
            raise TypeError(f"Tensor {name}: expected a numpy array, got {type(array).__name__}")
        self._name, self._array = name, array

    def name(self):
        return self._name

    def as_numpy(self):
        return self._array


class InferenceRequest:
    def __init__(self, inputs):
        self.inputs = {t.name(): t for t in inputs}


class InferenceResponse:
    def __init__(self, output_tensors, error=None, parameters=None):
        self.output_tensors, self.error, self.parameters = output_tensors, error, parameters or {}


def get_input_tensor_by_name(request, name):
    return request.inputs.get(name)
