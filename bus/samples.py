"""The sample stream's payload written from numpy: the bytes msgspec writes for a
:class:`~axiscal.schemas.SampleBatch`, without a Python float object per sample.

The contract is unchanged: a subscriber decodes the payload as a ``SampleBatch`` (its
fields in their order, MessagePack as msgspec writes it: a map keyed by field name, the tag
``kind`` first, every float as float 64 — ``0xcb`` and 8 bytes big-endian — and each int in
its shortest form). MessagePack spec, https://github.com/msgpack/msgpack/blob/master/spec.md:
fixarray ``0x90|n`` (n < 16), array 16 ``0xdc`` + 2 bytes, array 32 ``0xdd`` + 4 bytes,
positive fixint ``0x00``–``0x7f``. tests/bus/test_sample_payload.py pins byte identity with
``schemas.encode(batch)`` on random batches (NaN payloads, ±inf, −0.0, every header size,
status words beyond a fixint).

Why (issue 16): the daemon wakes every 10 ms for a batch of 100 samples, and on the shared
2-core machine each wake-up starts with cold caches: the list path — five ``tolist()``
(500 Python objects), a Struct, msgspec's walk over them — cost ~143 µs of CPU per batch
measured that way (warm: 8.6 µs), numpy writing each batch's payload ~210 µs. So the work
is done once per *block*: the simulated driver computes ~10 batches of samples at a time,
:class:`SampleRows` encodes the block's four float rows and its status words in a few
numpy passes on first use, and each batch's payload is then its slices of those bytes
between the keys and array headers, joined (~40 µs cold; benchmarks/NOTES.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from axiscal.schemas import SampleBatch, encode

# the Struct's own layout: a changed field list must fail here, not on the wire
_FIELDS = ("seq", "first_index", "t", "ch1_mm", "ch2_mm", "ch3_mm", "status", "version")
assert SampleBatch.__struct_fields__ == _FIELDS, SampleBatch.__struct_fields__
_CFG = SampleBatch.__struct_config__
#: map header (the fields and the tag), the tag, and the first key
_HEAD = bytes([0x80 | (len(_FIELDS) + 1)]) + encode(_CFG.tag_field) + encode(_CFG.tag) + encode("seq")
_KEY_FIRST, _KEY_T, _KEY_CH1, _KEY_CH2, _KEY_CH3, _KEY_STATUS = map(encode, _FIELDS[1:7])
_TAIL = encode("version") + encode(SampleBatch.__struct_defaults__[-1])
#: one float as MessagePack: the float 64 marker, then the value big-endian
_F64 = np.dtype([("marker", "u1"), ("value", ">f8")])
_F64_SIZE = _F64.itemsize  # 9


def _array_header(n: int) -> bytes:
    if n < 16:
        return bytes([0x90 | n])
    if n < 1 << 16:
        return b"\xdc" + n.to_bytes(2, "big")
    return b"\xdd" + n.to_bytes(4, "big")


class SampleRows:
    """A block of samples as numpy rows — time (daemon clock, epoch s), channels 1–3 (mm,
    before the beam sign), status words (``SIGNAL_*``) — and, from the first :meth:`payload`,
    their MessagePack. Arrays are not copied: they must not change afterwards."""

    __slots__ = ("rows", "status", "_floats", "_status")

    def __init__(self, t: np.ndarray, ch1: np.ndarray, ch2: np.ndarray, ch3: np.ndarray, status: np.ndarray):
        self.rows = (t, ch1, ch2, ch3)
        self.status = status
        self._floats: bytes | None = None
        self._status: bytes | None = None

    def __len__(self) -> int:
        return int(self.status.shape[0])

    def _encode(self) -> None:
        rec = np.empty((4, len(self)), dtype=_F64)
        rec["marker"] = 0xCB
        rec["value"] = self.rows  # one pass, big-endian
        self._floats = rec.tobytes()
        st = self.status
        # status words 0..127 are one byte each (positive fixint); others take msgspec's way per batch
        self._status = st.astype(np.uint8).tobytes() if not (st >> 7).any() else b""

    def payload(self, seq: int, first_index: int, start: int, n: int) -> bytes:
        """``schemas.encode`` of the batch of samples ``start … start + n − 1``, byte for byte."""
        if self._floats is None:
            self._encode()
        f, row = memoryview(self._floats), _F64_SIZE * len(self)
        a, b = _F64_SIZE * start, _F64_SIZE * (start + n)
        hdr = _array_header(n)
        status = (hdr + self._status[start:start + n]) if self._status or not len(self) else encode(self.status[start:start + n].tolist())
        return b"".join((_HEAD, encode(seq), _KEY_FIRST, encode(first_index),
                         _KEY_T, hdr, f[a:b], _KEY_CH1, hdr, f[row + a:row + b],
                         _KEY_CH2, hdr, f[2 * row + a:2 * row + b], _KEY_CH3, hdr, f[3 * row + a:3 * row + b],
                         _KEY_STATUS, status, _TAIL))


@dataclass(frozen=True, slots=True)
class SampleArrays:
    """One stream batch: samples ``start … start + n − 1`` of a :class:`SampleRows` block.

    Read like a :class:`~axiscal.schemas.SampleBatch` (``seq``, ``first_index``, ``t``,
    ``ch1_mm`` … ``status``, here numpy views); :meth:`payload` is what goes on the bus,
    :meth:`batch` the Struct with lists.
    """

    seq: int
    first_index: int
    block: SampleRows
    start: int
    n: int

    @classmethod
    def of(cls, seq: int, first_index: int, t, ch1_mm, ch2_mm, ch3_mm, status) -> "SampleArrays":
        rows = SampleRows(*(np.asarray(a, dtype=np.float64) for a in (t, ch1_mm, ch2_mm, ch3_mm)), np.asarray(status, dtype=np.int64))
        return cls(seq, first_index, rows, 0, len(rows))

    def _row(self, i: int) -> np.ndarray:
        return self.block.rows[i][self.start:self.start + self.n]

    @property
    def t(self) -> np.ndarray:
        return self._row(0)

    @property
    def ch1_mm(self) -> np.ndarray:
        return self._row(1)

    @property
    def ch2_mm(self) -> np.ndarray:
        return self._row(2)

    @property
    def ch3_mm(self) -> np.ndarray:
        return self._row(3)

    @property
    def status(self) -> np.ndarray:
        return self.block.status[self.start:self.start + self.n]

    def batch(self) -> SampleBatch:
        return SampleBatch(seq=self.seq, first_index=self.first_index, t=self.t.tolist(), ch1_mm=self.ch1_mm.tolist(),
                           ch2_mm=self.ch2_mm.tolist(), ch3_mm=self.ch3_mm.tolist(), status=self.status.tolist())

    def payload(self) -> bytes:
        """``schemas.encode(self.batch())``, byte for byte."""
        return self.block.payload(self.seq, self.first_index, self.start, self.n)


__all__ = ["SampleArrays", "SampleRows"]
