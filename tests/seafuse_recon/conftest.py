"""Fixtures of the reconstruction tests: a tiny rendered transforms.json scene."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    from seafuse_recon.synthetic import write_dataset

    torch.set_num_threads(1)
    return write_dataset(tmp_path_factory.mktemp("tiny_scene"), num_frames=8, width=24, height=18)
