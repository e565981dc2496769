"""The stream's payload written from numpy (bus/samples.py) is what msgspec writes for the
SampleBatch, byte for byte, so every subscriber decodes it as before (issue 16)."""

from __future__ import annotations

import msgspec
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from axiscal.bus.samples import SampleArrays, SampleRows
from axiscal.schemas import SampleBatch, encode


def _rows(rng: np.random.Generator, m: int, status_max: int = 8) -> SampleRows:
    v = rng.normal(size=(4, m)) * 10.0 ** rng.integers(-9, 12, size=(4, m))
    v[0] = 1.7e9 + np.arange(m) / 1e4
    odd = rng.random((4, m)) < 0.05  # NaN payloads (quiet, signalling, negative), ±inf, −0.0, subnormals
    specials = np.array([0x7FF8000000000000, 0x7FF0000000000001, 0xFFF8000000000123, 0x7FF0000000000000,
                         0xFFF0000000000000, 0x8000000000000000, 0x0000000000000001], dtype=np.uint64).view(np.float64)
    v[odd] = rng.choice(specials, size=int(odd.sum()))
    status = rng.integers(0, status_max, size=m, dtype=np.int64)
    return SampleRows(v[0].copy(), v[1].copy(), v[2].copy(), v[3].copy(), status)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.sampled_from([0, 1, 15, 16, 100, 1000, 65535, 65536]),
       seq=st.sampled_from([0, 1, 127, 128, 2**16, 2**31, 2**63 - 1]), first=st.sampled_from([0, 255, 2**32, 17_000_000_000_000]),
       status_max=st.sampled_from([1, 8, 128, 2**40]))
def test_each_batch_of_a_block_is_msgspec_s_bytes(seed, m, seq, first, status_max):
    rng = np.random.default_rng(seed)
    block = _rows(rng, m, status_max)
    if status_max > 128 and m:
        block.status[rng.integers(0, m)] = -5  # negative status words take msgspec's own way too
    starts = sorted({0, m // 3, m - min(m, 100), m}) if m else [0]
    for start in starts:
        for n in {0, min(1, m - start), min(100, m - start), m - start}:
            b = SampleArrays(seq, first, block, start, n)
            want = encode(b.batch())
            assert b.payload() == want
            back = msgspec.msgpack.decode(b.payload(), type=SampleBatch)  # what the worker, the gateway and clients do
            assert back.first_index == first and len(back.t) == n


def test_a_batch_reads_like_the_struct_and_of_builds_one_from_arrays():
    b = SampleArrays.of(3, 40, [1.0, 2.0], [0.1, 0.2], [0.3, 0.4], [0.5, 0.6], [0, 1])
    assert b.payload() == encode(SampleBatch(seq=3, first_index=40, t=[1.0, 2.0], ch1_mm=[0.1, 0.2], ch2_mm=[0.3, 0.4],
                                             ch3_mm=[0.5, 0.6], status=[0, 1]))
    assert len(b.t) == 2 and b.t[-1] == 2.0 and list(b.status) == [0, 1] and b.ch2_mm[0] == 0.3
