"""Backbone precision (precision.py): bfloat16 copies of the dense search's local heads."""

from __future__ import annotations

import dataclasses

import cv2
import pytest
import torch
import torch.nn.functional as F  # noqa: N812

from seafuse_common.config import ConfigError
from seafuse_fusion.matcher.canvas_maps import DENSE_BATCH_BYTES, dense_batch
from seafuse_fusion.matcher.data import load_pair
from seafuse_fusion.matcher.dense_search import DenseSearchConfig
from seafuse_fusion.matcher.geometry import pck
from seafuse_fusion.matcher.matching_config import MatchingConfig
from seafuse_fusion.matcher.pipeline import CrossModalPipeline
from seafuse_fusion.matcher.precision import (
    LowPrecisionLocal,
    at_precision,
    element_size,
    native_bf16,
    resolve_precision,
)
from seafuse_fusion.matcher.weights import SEARCH_CHECKPOINT, for_inference, load_search_net, resolve
from tests.helpers import data_path, requires_data

DEPTH = data_path("srif/Optical-Depth")


def test_native_bf16_reads_the_cpu_flags(tmp_path):
    with_flag, without = tmp_path / "with", tmp_path / "without"
    with_flag.write_text("processor : 0\nflags : fpu sse2 avx2 avx512f avx512_bf16\n")
    without.write_text("processor : 0\nflags : fpu sse2 avx2 avx512f avx512bw\n")
    assert native_bf16(with_flag) == torch.backends.mkldnn.is_available()
    assert not native_bf16(without)
    assert not native_bf16(tmp_path / "missing")


def test_resolve_precision_names_and_auto():
    assert resolve_precision("float32") == torch.float32
    assert resolve_precision("bfloat16") == torch.bfloat16
    assert resolve_precision("auto") == (torch.bfloat16 if native_bf16() else torch.float32)
    with pytest.raises(ValueError, match="float16"):
        resolve_precision("float16")
    with pytest.raises(ConfigError, match="dense.precision"):
        DenseSearchConfig(precision="float16").validate()


def test_float32_keeps_the_network_and_bfloat16_copies_it():
    net = for_inference(load_search_net(resolve(SEARCH_CHECKPOINT)))
    assert at_precision(net, torch.float32) is net
    wrapped = at_precision(net, torch.bfloat16)
    assert isinstance(wrapped, LowPrecisionLocal) and wrapped.stride == 8 and wrapped.dtype == torch.bfloat16
    assert all(p.dtype == torch.bfloat16 for p in wrapped.parameters())
    assert all(p.dtype == torch.float32 for p in net.parameters())  # a converted copy: the network itself stays
    assert element_size(net) == 4 and element_size(wrapped) == 2


def test_bfloat16_copy_gives_the_autocast_values_bit_for_bit():
    """Weights converted once give exactly what CPU autocast of the float32 network gives (it converts them at
    every call)."""
    torch.manual_seed(1)
    images = torch.rand(2, 1, 64, 96)
    net = for_inference(load_search_net(resolve(SEARCH_CHECKPOINT)))
    low = LowPrecisionLocal(net, torch.bfloat16)
    with torch.inference_mode():
        with torch.autocast("cpu", dtype=torch.bfloat16):
            autocast_desc, autocast_score = net(images)
        desc, score = low(images)
        assert torch.equal(desc, autocast_desc.float()) and torch.equal(score, autocast_score.float())
        assert torch.equal(low.describe(images), desc)


def test_dense_batch_holds_the_same_bytes_at_each_precision():
    assert dense_batch((256, 256), 4) == 6 and dense_batch((256, 256), 2) == 12
    assert dense_batch((144, 256), 2) == DENSE_BATCH_BYTES // (144 * 256 * 2) == 21
    assert dense_batch((4096, 4096), 4) == 1


def test_bfloat16_descriptors_are_float32_and_close_to_the_float32_ones():
    """The search's descriptors at bfloat16: float32 tensors of the same shape, unit descriptors within
    a small angle of the float32 pass (the search only needs its arg-max cells to stay)."""
    torch.manual_seed(0)
    images = F.avg_pool2d(torch.rand(3, 1, 136, 136), 9, stride=1)  # smooth content, 128 x 128
    net = for_inference(load_search_net(resolve(SEARCH_CHECKPOINT)))
    low = LowPrecisionLocal(net, torch.bfloat16)
    with torch.inference_mode():
        exact, reduced = net.describe(images), low.describe(images)
        desc, score = low(images)
    assert reduced.dtype == torch.float32 and reduced.shape == exact.shape == (3, 64, 16, 16)
    assert desc.dtype == score.dtype == torch.float32 and score.shape == (3, 1, 16, 16)
    cosine = F.cosine_similarity(exact, reduced, dim=1)
    assert cosine.min() > 0.995 and cosine.mean() > 0.999
    assert not torch.equal(exact, reduced)  # it did run at the lower precision


@requires_data("srif/Optical-Depth/gt_41.txt")
def test_a_bfloat16_dense_match_gives_the_float32_fit():
    """The node's search on a real 512 px pair: the same discrete peak and polished fit at both precisions."""
    sample = load_pair(DEPTH, 41)
    image0, image1 = (cv2.resize(image, (512, 512)) for image in (sample.image0, sample.image1))
    node = MatchingConfig()
    fits = {}
    for precision in ("float32", "bfloat16"):
        pipe = CrossModalPipeline(dataclasses.replace(node, dense=dataclasses.replace(node.dense, precision=precision)))
        assert pipe.dense_dtype == resolve_precision(precision)
        fits[precision] = pipe.match(image0, image1)
    exact, reduced = fits["float32"], fits["bfloat16"]
    assert reduced.rotation_deg == pytest.approx(exact.rotation_deg, abs=0.5)
    agreement = pck(reduced.homography.H, exact.homography.H, size0=(512, 512), size1=(512, 512))
    assert agreement["pck1"] == 100.0, agreement
    assert reduced.verify_score == pytest.approx(exact.verify_score, abs=0.01)
