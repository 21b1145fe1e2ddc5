"""bench-detector-real scores every network on frames at its own input size."""

from __future__ import annotations

from seafuse_fusion.detector.bench_real import FramesBySize
from seafuse_fusion.detector.config import load_profile
from tests.seafuse_bags.astyx_fixture import write_astyx_folder


def test_each_network_gets_the_frames_at_its_own_input_size(tmp_path):
    folder = write_astyx_folder(tmp_path / "astyx", frames=2)
    shipped = load_profile("astyx")
    larger = shipped.with_image_size(768, 232)
    sized = FramesBySize(folder, [0, 1], cache=tmp_path / "cache")
    small, large = sized.of(shipped), sized.of(larger)
    assert [f["image"].shape for f in small] == [(152, 512, 3)] * 2
    assert [f["image"].shape for f in large] == [(232, 768, 3)] * 2
    assert sized.of(shipped) is small and sized.skipped == []
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == ["512x152", "768x232"]
    assert [f["index"] for f in large] == [f["index"] for f in small] == [0, 1]
