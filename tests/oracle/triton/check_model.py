"""Runs docs/triton/framescope-oracle/1/model.py's execute() on JPEG files
and compares its answer with framescope-oracle's detector (expected.json,
written by tests/oracle/triton_model_test.cpp from the C++ Detector on the
same files). Exit 0 when they agree; otherwise prints each difference.

  check_model.py REPOSITORY EXPECTED_JSON IMAGE...

REPOSITORY is a Triton model repository holding framescope-oracle/
(config.pbtxt, 1/model.py, 1/centernet.onnx)."""

import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # the stand-in
import triton_python_backend_utils as pb_utils  # noqa: E402

repository, expected_path, images = sys.argv[1], sys.argv[2], sys.argv[3:]
model_dir = os.path.join(repository, "framescope-oracle")
sys.path.insert(0, os.path.join(model_dir, "1"))
import model  # noqa: E402


def parameters_of(config_text):
    """The parameters { key: ... value: { string_value: ... } } of a
    config.pbtxt, as Triton hands them to initialize() in model_config."""
    out, key = {}, None
    for line in config_text.splitlines():
        line = line.strip()
        if line.startswith("key:"):
            key = line.split('"')[1]
        elif line.startswith("value:") and key:
            out[key] = {"string_value": line.split('"')[1]}
            key = None
    return out


with open(os.path.join(model_dir, "config.pbtxt")) as f:
    config = {"name": "framescope-oracle", "parameters": parameters_of(f.read())}
m = model.TritonPythonModel()
m.initialize({"model_config": json.dumps(config), "model_repository": model_dir,
              "model_version": "1"})

blobs = [open(p, "rb").read() for p in images]
blobs.append(b"\xff\xd8 not really a JPEG")  # a bad image fails itself, not the batch
request = pb_utils.InferenceRequest(
    [pb_utils.Tensor("IMAGES", np.array(blobs, dtype=np.object_))])
# Two requests in one execute(), as Triton's scheduler may hand them.
responses = m.execute([request, request])
assert len(responses) == 2, len(responses)

with open(expected_path) as f:
    expected = json.load(f)
problems = []
for r in responses:
    out = {t.name(): t.as_numpy() for t in r.output_tensors}
    detections, errors = out["DETECTIONS"], out["ERRORS"]
    if detections.dtype != np.float32 or detections.ndim != 2 or detections.shape[1] != 7:
        problems.append(f"DETECTIONS is {detections.dtype} {detections.shape}, not FP32 [M, 7]")
    if errors.shape != (len(blobs),):
        problems.append(f"ERRORS has shape {errors.shape}, not [{len(blobs)}]")
    if r.parameters.get("MODEL_VERSION") != expected["model_version"]:
        problems.append(f"MODEL_VERSION {r.parameters.get('MODEL_VERSION')!r}, "
                        f"expected {expected['model_version']!r}")
    for i, image in enumerate(expected["images"]):
        if errors[i] != b"":
            problems.append(f"image {i}: error {errors[i]!r}")
        got = detections[detections[:, 0] == i]
        want = np.array(image, np.float32).reshape(-1, 7)
        if got.shape != want.shape:
            problems.append(f"image {i}: {len(got)} detections, the C++ detector {len(want)}")
            continue
        for k, (g, w) in enumerate(zip(got, want)):
            if g[1] != w[1] or abs(g[2] - w[2]) > 1e-4 or np.max(np.abs(g[3:] - w[3:])) > 0.05:
                problems.append(f"image {i} detection {k}: {g.tolist()} vs {w.tolist()}")
    bad = errors[len(blobs) - 1].decode()
    if not bad.startswith("JPEG: ") and "not a JPEG" not in bad and "truncated" not in bad:
        problems.append(f"the bad image's error is {bad!r}")
for p in problems:
    print(p)
total = sum(len(i) for i in expected["images"])
print(f"{len(expected['images'])} images, {total} detections: "
      f"{'same as the C++ detector' if not problems else f'{len(problems)} differences'}")
sys.exit(1 if problems else 0)
