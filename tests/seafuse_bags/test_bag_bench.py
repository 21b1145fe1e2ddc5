"""bench_bag_io runs end to end on a small payload and reports consistent numbers."""

from seafuse_bags.bag_bench import bench_bag_io, format_table


def test_bench_bag_io_small(tmp_path):
    result = bench_bag_io(tmp_path, target_mb=1.0, repeats=1)
    assert result["read_count_ok"] and result["messages"] >= 2
    for key in ("plain_write_mb_s", "plain_read_mb_s", "zstd_write_mb_s", "zstd_read_mb_s", "baseline_read_mb_s"):
        assert result[key] > 0
    assert 0 < result["zstd_size_ratio"] < 1.0  # the images compress
    assert "zstd" in format_table(result)
    assert list(tmp_path.iterdir()) == []  # cleans up after itself
