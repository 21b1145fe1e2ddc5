"""cpu.py: the native bfloat16 check and the CPU signature, on cpuinfo files written here."""

from seafuse_common.cpu import cpu_has_native_bf16, cpu_signature

CPUINFO = """processor\t: {n}
vendor_id\t: AuthenticAMD
model name\t: AMD EPYC
cpu MHz\t\t: {mhz}
flags\t\t: fpu sse2 avx2 {extra}
"""


def _cpuinfo(tmp_path, name: str, extra: str, *, cores: int = 2) -> object:
    path = tmp_path / name
    path.write_text("\n".join(CPUINFO.format(n=n, mhz=2000 + 37 * n, extra=extra) for n in range(cores)))
    return path


def test_native_bf16_is_read_from_the_flags(tmp_path):
    assert cpu_has_native_bf16(_cpuinfo(tmp_path, "amx", "amx_bf16 amx_tile"))
    assert cpu_has_native_bf16(_cpuinfo(tmp_path, "avx512", "avx512f avx512_bf16"))
    assert not cpu_has_native_bf16(_cpuinfo(tmp_path, "plain", "avx512f"))
    assert not cpu_has_native_bf16(tmp_path / "missing")


def test_signature_names_the_model_and_flags_not_the_clock_or_core_count(tmp_path):
    base = cpu_signature(_cpuinfo(tmp_path, "a", "avx512f"))
    assert len(base) == 8 and int(base, 16) >= 0
    assert cpu_signature(_cpuinfo(tmp_path, "b", "avx512f", cores=4)) == base  # more cores, other clocks
    assert cpu_signature(_cpuinfo(tmp_path, "c", "avx512f avx512_bf16")) != base  # another instruction set
    assert len(cpu_signature(tmp_path / "missing")) == 8  # no procfs: the architecture names it
