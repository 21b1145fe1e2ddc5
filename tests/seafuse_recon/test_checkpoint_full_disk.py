"""Full disk (issue 39): a checkpoint written onto a full 4 MiB tmpfs fails with the previous
checkpoint byte-identical and loadable and no temporary file left; the trainer keeps training and
the next checkpoint, once there is space again, is written. The node turns the failure into a WARN
fault on /diagnostics (trainer_node.write_checkpoint)."""

from __future__ import annotations

import pytest

from seafuse_recon.checkpoint import load_trainer, save_checkpoint
from tests.seafuse_bags.test_full_disk import _fill, small_disk  # noqa: F401 (fixture)
from tests.seafuse_recon.test_checkpoint import config, frames, trained  # noqa: F401 (fixtures)


def test_a_checkpoint_on_a_full_disk_keeps_the_previous_one_and_training_goes_on(trained, small_disk):  # noqa: F811
    trainer, _ = trained
    path = small_disk / "checkpoint.pt"
    first = save_checkpoint(trainer, path)
    before = path.read_bytes()
    assert first.bytes < 2**20  # two fit on the disk, so the disk (not the size) makes the second fail
    _fill(small_disk / "filler")
    trainer.fit(seconds=1e9, max_steps=trainer.step_count + 3)
    with pytest.raises((OSError, RuntimeError)):
        save_checkpoint(trainer, path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in small_disk.iterdir()) == ["checkpoint.pt", "filler"]  # no temporary left
    loaded, _notes = load_trainer(path, config=config(), capacity=trainer.capacity)
    assert loaded.step_count == first.step
    steps = trainer.step_count
    trainer.fit(seconds=1e9, max_steps=steps + 2)
    assert trainer.step_count == steps + 2
    (small_disk / "filler").unlink()
    assert save_checkpoint(trainer, path).step == steps + 2
