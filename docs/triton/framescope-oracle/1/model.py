"""FrameScope's labelling oracle as a Triton Python-backend model.

Serves the contract of docs/oracle-protocol.md: input IMAGES (BYTES [N], one
JPEG each), outputs DETECTIONS (FP32 [M, 7]: image, class, score, x1, y1, x2,
y2 in the image's pixels) and ERRORS (BYTES [N], "" for a labelled image),
and the model version in the response's parameters (MODEL_VERSION). It
decodes exactly as framescope-oracle does (oracle/detector.cpp): the JPEG's
declared size checked before decoding, OpenCV's decoder and DNN module,
CenterNet's 3x3 peak decoding at the score threshold, the best 100
candidates, boxes scaled to the image and clipped, class-wise NMS.

The model file is centernet.onnx next to this file (docs/models.md).
tests/oracle/triton_model_test.cpp runs execute() here, under a stand-in for
triton_python_backend_utils, and compares it with the C++ detector.
"""

import hashlib
import json
import os

import cv2
import numpy as np
import triton_python_backend_utils as pb_utils

INPUT = 512  # the network's input side
GRID = 128  # its output grid: stride 4
STRIDE = INPUT // GRID
MAX_DETECTIONS = 100
MAX_PIXELS = 40_000_000  # as DetectorOptions::max_image_pixels


def jpeg_size(data):
    """(width, height) from the JPEG's frame header, or raise ValueError
    with the message framescope-oracle gives (base/jpeg_size.cpp)."""
    if len(data) < 4 or data[0] != 0xFF or data[1] != 0xD8:
        raise ValueError(f"not a JPEG ({len(data)} bytes, no SOI marker)")
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            raise ValueError(f"JPEG: no marker at byte {i}")
        m = data[i + 1]
        if m == 0xFF:
            i += 1
            continue
        if m in (0xD9, 0xDA):
            break
        if 0xD0 <= m <= 0xD7 or m == 0x01:
            i += 2
            continue
        length = (data[i + 2] << 8) | data[i + 3]
        if length < 2:
            raise ValueError(f"JPEG: segment length {length}")
        if 0xC0 <= m <= 0xCF and m not in (0xC4, 0xC8, 0xCC):
            if i + 9 > len(data):
                break
            height = (data[i + 5] << 8) | data[i + 6]
            width = (data[i + 7] << 8) | data[i + 8]
            if width == 0 or height == 0:
                raise ValueError("JPEG: frame header with size 0")
            return width, height
        i += 2 + length
    raise ValueError("JPEG: no frame header (SOF) before the scan or the end of the data")


def checked_jpeg_size(data):
    width, height = jpeg_size(data)
    if width * height > MAX_PIXELS:
        raise ValueError(f"JPEG of {width}x{height} pixels: over the limit of {MAX_PIXELS}")
    end = len(data)
    while end > 2 and data[end - 1] == 0x00:
        end -= 1
    if end < 4 or data[end - 2] != 0xFF or data[end - 1] != 0xD9:
        raise ValueError(f"truncated JPEG: {len(data)} bytes without the end-of-image marker")
    return width, height


def iou(a, b):
    iw = min(a[2], b[2]) - max(a[0], b[0])
    ih = min(a[3], b[3]) - max(a[1], b[1])
    if iw <= 0 or ih <= 0:
        return 0.0
    inter = iw * ih
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


class TritonPythonModel:
    def initialize(self, args):
        config = json.loads(args["model_config"])
        params = {k: v["string_value"] for k, v in config.get("parameters", {}).items()}
        self.score_threshold = float(params.get("score_threshold", "0.3"))
        self.nms_iou = float(params.get("nms_iou", "0.5"))
        path = os.path.join(args["model_repository"], args["model_version"], "centernet.onnx")
        with open(path, "rb") as f:
            self.version = "centernet-mbv3-" + hashlib.sha256(f.read()).hexdigest()[:12]
        self.net = cv2.dnn.readNetFromONNX(path)
        self.net.setPreferableBackend(cv2.dnn.DNN_BACKEND_OPENCV)

    def detect(self, data):
        """Detections [class, score, x1, y1, x2, y2] of one JPEG, best first."""
        checked_jpeg_size(data)
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if image is None:
            raise ValueError(f"not a decodable image ({len(data)} bytes)")
        blob = cv2.dnn.blobFromImage(image, 1.0, (INPUT, INPUT), swapRB=True, crop=False)
        self.net.setInput(blob)
        heat, wh = self.net.forward(["keypoints", "wh"])
        heat, wh = heat[0], wh[0]  # [80, 128, 128], [4, 128, 128]
        # A peak: at least the threshold and no neighbour in its 3x3 greater.
        padded = np.pad(heat, ((0, 0), (1, 1), (1, 1)), constant_values=-np.inf)
        neighbours = np.max(
            [padded[:, 1 + dy:1 + dy + GRID, 1 + dx:1 + dx + GRID]
             for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dy, dx) != (0, 0)], axis=0)
        classes, ys, xs = np.nonzero((heat >= self.score_threshold) & (heat >= neighbours))
        scores = heat[classes, ys, xs]
        order = np.argsort(-scores, kind="stable")[:MAX_DETECTIONS]
        sx, sy = image.shape[1] / INPUT, image.shape[0] / INPUT
        w, h = float(image.shape[1]), float(image.shape[0])
        boxes = []
        for k in order:
            c, y, x = int(classes[k]), int(ys[k]), int(xs[k])
            x1 = np.float32(x * STRIDE) - wh[0, y, x]
            y1 = np.float32(y * STRIDE) - wh[1, y, x]
            x2 = np.float32(x * STRIDE) + wh[2, y, x]
            y2 = np.float32(y * STRIDE) + wh[3, y, x]
            box = [min(max(float(x1) * sx, 0.0), w), min(max(float(y1) * sy, 0.0), h),
                   min(max(float(x2) * sx, 0.0), w), min(max(float(y2) * sy, 0.0), h)]
            if box[2] <= box[0] or box[3] <= box[1]:
                continue
            boxes.append((c, float(scores[k]), box))
        kept = []
        for c, score, box in boxes:
            if all(kc != c or iou(kb, box) <= self.nms_iou for kc, _, kb in kept):
                kept.append((c, score, box))
        return [[c, score] + box for c, score, box in kept]

    def execute(self, requests):
        responses = []
        for request in requests:
            images = pb_utils.get_input_tensor_by_name(request, "IMAGES").as_numpy().reshape(-1)
            rows, errors = [], []
            for i, data in enumerate(images):
                try:
                    detections = self.detect(bytes(data))
                except (ValueError, cv2.error) as e:
                    errors.append(str(e).encode())
                    continue
                errors.append(b"")
                rows.extend([float(i)] + d for d in detections)
            outputs = [
                pb_utils.Tensor("DETECTIONS", np.array(rows, np.float32).reshape(-1, 7)),
                pb_utils.Tensor("ERRORS", np.array(errors, dtype=np.object_)),
            ]
            try:
                response = pb_utils.InferenceResponse(
                    output_tensors=outputs, parameters={"MODEL_VERSION": self.version})
            except TypeError:  # a Triton from before response parameters (early 2025)
                response = pb_utils.InferenceResponse(output_tensors=outputs)
            responses.append(response)
        return responses
