#!/usr/bin/env python3
"""Build the ONNX test models of `--method onnx:` with the `onnx` package (random weights, fixed
seed) and their reference outputs from onnxruntime. simrun's outputs (tract) must match these within
1e-4 relative (crates/methods/tests/onnx.rs).

    pip install onnx onnxruntime numpy
    python3 tests/onnx/make_models.py            # writes tests/onnx/*.onnx and *.ref.json
    python3 tests/onnx/make_models.py --check    # re-runs onnxruntime on the committed files

Models:
- mono_unet: a small U-Net on RGB (NCHW, 1x3x32x32, 0-1): Conv, BatchNormalization, LeakyRelu,
  Relu, ConvTranspose, Concat, Resize, Sigmoid; metric depth 0-60 m, 1x1x32x32.
- flow_net: RGB plus the Farnebaeck flow (NHWC, 1x32x32x5, BGR 0-255 with mean/std), inverse depth
  out, 1x32x32x1. Like `ours`, it sees the previous frame through the flow.
- mono_unet_batch: mono_unet's graph (its own random weights) with a dynamic batch dimension `N`
  (Nx3x32x32 in, Nx1x32x32 out): what `--batch B` stacks B frames into (its reference is a batch
  of 2).
"""
import json
import sys
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

HERE = Path(__file__).resolve().parent
rng = np.random.default_rng(2023)


def weight(name, shape, scale=None):
    fan_in = int(np.prod(shape[1:])) if len(shape) > 1 else shape[0]
    s = scale if scale is not None else 1.0 / np.sqrt(fan_in)
    return numpy_helper.from_array((rng.standard_normal(shape) * s).astype(np.float32), name)


class Net:
    def __init__(self):
        self.nodes, self.inits, self.n = [], [], 0

    def name(self, kind):
        self.n += 1
        return f"{kind}{self.n}"

    def conv(self, x, cin, cout, k=3, stride=1, pad=1):
        w, b, y = self.name("w"), self.name("b"), self.name("conv")
        self.inits += [weight(w, [cout, cin, k, k]), weight(b, [cout], 0.1)]
        self.nodes.append(helper.make_node("Conv", [x, w, b], [y], kernel_shape=[k, k],
                                           strides=[stride, stride], pads=[pad] * 4))
        return y

    def deconv(self, x, cin, cout):
        w, y = self.name("w"), self.name("deconv")
        self.inits.append(weight(w, [cin, cout, 4, 4]))
        self.nodes.append(helper.make_node("ConvTranspose", [x, w], [y], kernel_shape=[4, 4],
                                           strides=[2, 2], pads=[1, 1, 1, 1]))
        return y

    def bn(self, x, c):
        names = [self.name(k) for k in ("g", "be", "m", "v")]
        vals = [1.0 + 0.1 * rng.standard_normal(c), 0.1 * rng.standard_normal(c),
                0.1 * rng.standard_normal(c), 1.0 + 0.2 * rng.random(c)]
        self.inits += [numpy_helper.from_array(v.astype(np.float32), n) for n, v in zip(names, vals)]
        y = self.name("bn")
        self.nodes.append(helper.make_node("BatchNormalization", [x] + names, [y], epsilon=1e-5))
        return y

    def op(self, kind, inputs, **attrs):
        y = self.name(kind.lower())
        self.nodes.append(helper.make_node(kind, inputs, [y], **attrs))
        return y

    def const(self, value):
        n = self.name("c")
        self.inits.append(numpy_helper.from_array(np.asarray(value, dtype=np.float32), n))
        return n

    def model(self, inp, in_shape, out, out_shape, name):
        graph = helper.make_graph(
            self.nodes, name,
            [helper.make_tensor_value_info("input", TensorProto.FLOAT, in_shape)],
            [helper.make_tensor_value_info(out, TensorProto.FLOAT, out_shape)],
            self.inits)
        m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)],
                              producer_name="simrun tests/onnx/make_models.py")
        m.ir_version = 8
        onnx.checker.check_model(m)
        return m


def unet(net, x, cin):
    """Down twice, up twice with a skip: the paper's generator in miniature."""
    e1 = net.op("LeakyRelu", [net.bn(net.conv(x, cin, 8, stride=2), 8)], alpha=0.2)     # 16
    e2 = net.op("Relu", [net.bn(net.conv(e1, 8, 16, stride=2), 16)])                    # 8
    d1 = net.op("Relu", [net.bn(net.deconv(e2, 16, 8), 8)])                             # 16
    cat = net.op("Concat", [d1, e1], axis=1)
    f = net.op("Relu", [net.conv(cat, 16, 8)])
    scales = net.const([1.0, 1.0, 2.0, 2.0])
    up = net.name("resize")
    net.nodes.append(helper.make_node("Resize", [f, "", scales], [up], mode="nearest"))  # 32
    return net.op("Sigmoid", [net.conv(up, 8, 1)])


def mono_unet():
    net = Net()
    y = net.op("Mul", [unet(net, "input", 3), net.const(60.0)])
    return net.model("input", [1, 3, 32, 32], y, [1, 1, 32, 32], "mono_unet")


def mono_unet_batch():
    net = Net()
    y = net.op("Mul", [unet(net, "input", 3), net.const(60.0)])
    return net.model("input", ["N", 3, 32, 32], y, ["N", 1, 32, 32], "mono_unet_batch")


def flow_net():
    net = Net()
    nchw = net.op("Transpose", ["input"], perm=[0, 3, 1, 2])
    s = unet(net, nchw, 5)
    inv = net.op("Add", [net.op("Mul", [s, net.const(2.0)]), net.const(0.01)])
    y = net.op("Transpose", [inv], perm=[0, 2, 3, 1])
    return net.model("input", [1, 32, 32, 5], y, [1, 32, 32, 1], "flow_net")


def reference(path, shape):
    import onnxruntime as ort
    x = np.random.default_rng(7).random(shape, dtype=np.float32)
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    y = sess.run(None, {"input": x})[0]
    return x, y


def main():
    check = "--check" in sys.argv
    worst = 0.0
    for name, make, shape in [("mono_unet", mono_unet, [1, 3, 32, 32]),
                              ("flow_net", flow_net, [1, 32, 32, 5]),
                              ("mono_unet_batch", mono_unet_batch, [2, 3, 32, 32])]:
        path = HERE / f"{name}.onnx"
        ref_path = HERE / f"{name}.ref.json"
        if not check:
            onnx.save(make(), str(path))
        x, y = reference(path, shape)
        if check:
            ref = json.loads(ref_path.read_text())
            want = np.asarray(ref["output"], dtype=np.float32).reshape(ref["output_shape"])
            got_in = np.asarray(ref["input"], dtype=np.float32).reshape(ref["input_shape"])
            assert np.array_equal(got_in, x), f"{name}: reference input differs"
            rel = float(np.max(np.abs(want - y)) / np.max(np.abs(y)))
            worst = max(worst, rel)
            assert rel <= 1e-6, f"{name}: onnxruntime now gives {rel} relative difference"
        else:
            ref_path.write_text(json.dumps({
                "input_shape": list(x.shape), "input": [float(v) for v in x.ravel()],
                "output_shape": list(y.shape), "output": [float(v) for v in y.ravel()],
                "onnxruntime": __import__("onnxruntime").__version__,
            }))
            print(f"wrote {path.name} ({path.stat().st_size} bytes) and {ref_path.name}")
    if check:
        print(f"onnxruntime reproduces the committed reference outputs (worst relative difference {worst:.1e})")


if __name__ == "__main__":
    main()
