"""A frame's EXR channels made on the device (fogvol.sequence.planar) against NumPy's casts of
the same layers (fogvol.sequence.output.exr_channels and fogvol.io.encode_channels, the host's
path): bit for bit, and the same errors for what cannot be stored."""

from types import SimpleNamespace

import numpy as np
import pytest
import warp as wp

from fogvol.errors import FogvolError
from fogvol.io import encode_channels
from fogvol.sequence.frames import FrameOptions, parse_layers
from fogvol.sequence.output import exr_channels
from fogvol.sequence.frames import stored_channels
from fogvol.sequence.planar import PlanarFrame

H, W = 6, 9
FIELDS = ("beauty", "fog", "surface", "depth", "fill", "shaded")
# values where a cast to half is easy to get wrong: ties, subnormals, the largest finite, signed zero
EDGES = np.array([0.0, -0.0, 1e-8, 6.0e-8, 3.0e-5, 1.0 + 2.0 ** -11, 1.0 + 3 * 2.0 ** -11, 2049.0, 65504.0,
                  65519.0, -65519.0, 1e-3, 0.1], np.float32)


def frame(rng, peak=None, where="fog", value=None):
    def layer(*shape):
        a = (rng.standard_normal(shape) * 300.0).astype(np.float32)
        a.reshape(-1)[: len(EDGES)] = EDGES
        return a

    host = {"beauty": layer(H, W, 3), "fog": layer(H, W, 3), "surface": layer(H, W, 3), "depth": layer(H, W),
            "fill": layer(H, W), "shaded": layer(H, W)}
    if value is not None:
        host[where].reshape(-1)[17] = value
    dev = {k: wp.array(v, dtype=wp.vec3 if v.ndim == 3 else float, device="cpu") for k, v in host.items()}
    return host, SimpleNamespace(**dev)


@pytest.mark.parametrize("spec", [None, "beauty:half,fog:half,depth", "depth:half,cost,surface:half", "fog"])
def test_the_devices_channels_are_numpys_casts_bit_for_bit(spec):
    host, result = frame(np.random.default_rng(3))
    layers = parse_layers(spec)
    P = PlanarFrame(stored_channels(layers), (H, W), "cpu")
    P.launch(result)
    got, half = P.stored("f.exr")
    want, want_half = exr_channels(host, FrameOptions(layers=layers))
    want = encode_channels("f.exr", want, want_half)
    assert half == want_half and list(got) == list(want)
    for name, a in want.items():
        bits = np.uint16 if a.dtype == np.float16 else np.uint32
        assert got[name].dtype == a.dtype and got[name].flags.c_contiguous
        assert np.array_equal(got[name].view(bits), a.view(bits)), name
    # a slot's planes are rewritten, and its checks cleared, by its next frame
    host2, result2 = frame(np.random.default_rng(4))
    P.launch(result2)
    got2, _ = P.stored("f.exr")
    want2 = encode_channels("f.exr", *exr_channels(host2, FrameOptions(layers=layers)))
    assert all(np.array_equal(got2[k], want2[k]) for k in want2)


# the value replaces entry 17 of the flattened layer: a colour layer's pixel (0, 5), channel B
@pytest.mark.parametrize("where, value, spec, message", [
    ("fog", 65520.0, "beauty,fog:half", "channel fog.B holds values up to 6.55e+04, beyond half floats' 65504"),
    ("depth", -1e6, "depth:half", "channel depth.Z holds values up to 1e+06, beyond half floats' 65504"),
    ("beauty", np.nan, "beauty", "non-finite values in channel B"),
    ("fill", np.inf, "cost", "non-finite values in channel cost.fill"),
    ("surface", np.nan, "surface:half", "non-finite values in channel surface.B"),
])
def test_what_cannot_be_stored_is_the_same_error(where, value, spec, message):
    host, result = frame(np.random.default_rng(5), where=where, value=value)
    layers = parse_layers(spec)
    P = PlanarFrame(stored_channels(layers), (H, W), "cpu")
    P.launch(result)
    with pytest.raises(FogvolError) as got:
        P.stored("f.exr")
    with pytest.raises(FogvolError) as want:
        encode_channels("f.exr", *exr_channels(host, FrameOptions(layers=layers)))
    assert message in str(got.value) and str(got.value) == str(want.value)
