"""The CPU class from /proc/cpuinfo texts of the three kinds of machine we meet."""

from __future__ import annotations

from hw import parse_cpuinfo

ZEN3 = "processor: 0\nmodel name: AMD EPYC 7B13\nflags: fpu sse2 avx fma avx2 bmi2\n"
ZEN4 = (
    "processor: 0\nmodel name: AMD EPYC 9B14\n"
    "flags: avx fma avx2 avx512f avx512bw avx512_bf16 avx512_vnni\n"
    "processor: 1\nmodel name: AMD EPYC 9B14\nflags: avx fma avx2 avx512f\n"
)
SPR = (
    "model name: Intel Xeon Platinum 8481C\n"
    "flags: avx2 fma avx512f avx512_bf16 amx_tile amx_bf16 amx_int8\n"
)
OLD = "model name: Intel Core 2\nflags: sse2 ssse3\n"


def test_classes_from_flags():
    assert [parse_cpuinfo(t, 2).native for t in (SPR, ZEN4, ZEN3, OLD)] == [
        "amx",
        "avx512",
        "avx2",
        "baseline",
    ]


def test_bf16_is_native_only_on_bf16_units():
    assert parse_cpuinfo(SPR, 2).native_bf16
    assert parse_cpuinfo(ZEN4, 2).native_bf16  # AVX-512 BF16 of the first processor
    assert not parse_cpuinfo(ZEN3, 2).native_bf16
    assert parse_cpuinfo(ZEN4, 2).vnni and not parse_cpuinfo(ZEN3, 2).vnni


def test_the_onednn_cap_lowers_the_class_and_turns_native_bf16_off():
    capped = parse_cpuinfo(SPR, 2, "AVX2")
    assert (capped.native, capped.isa, capped.native_bf16) == ("amx", "avx2", False)
    assert capped.describe() == "Intel Xeon Platinum 8481C: avx2, capped from amx, 2 CPUs"
    # a cap above the hardware changes nothing
    assert parse_cpuinfo(ZEN3, 2, "AVX512_CORE").isa == "avx2"
    assert parse_cpuinfo(ZEN3, 4).describe() == "AMD EPYC 7B13: avx2, 4 CPUs"


def test_a_text_without_model_or_flags():
    info = parse_cpuinfo("", 1)
    assert (info.model, info.native, info.cpus) == ("unknown CPU", "baseline", 1)
