"""Map and heatmap codecs: exact round trips and errors that say what is wrong."""

from __future__ import annotations

import base64

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from thinkbot.client import (
    HeatmapEncoding,
    MapDecodeError,
    MapEncodeError,
    MapEncoding,
    SemanticMap,
    decode_heatmap,
    decode_map,
    encode_heatmap,
    encode_map,
)

CATS = ["obstacle", "Fridge", "Mug"]


def _binary(c: int, h: int, w: int, seed: int) -> np.ndarray:
    return (np.random.default_rng(seed).random((c, h, w)) > 0.5).astype(np.float32)


@settings(max_examples=30, deadline=None)
@given(
    c=st.integers(1, 5),
    h=st.integers(1, 9),
    w=st.integers(1, 9),
    seed=st.integers(0, 2**16),
    encoding=st.sampled_from(list(MapEncoding)),
)
def test_binary_maps_round_trip_exactly_in_every_encoding(
    c: int, h: int, w: int, seed: int, encoding: MapEncoding
) -> None:
    grid = _binary(c, h, w, seed)
    names = ["obstacle", "explored", "agent", "visited", "Fridge"][:c]
    decoded = decode_map(encode_map(grid, names, encoding))
    assert decoded.dtype == np.float32
    assert decoded.shape == (c, h, w)
    np.testing.assert_array_equal(decoded, grid)


def test_axes_are_channel_row_column() -> None:
    grid = np.zeros((3, 4, 6), dtype=np.float32)
    grid[1, 2, 5] = 1.0  # Fridge at x=5 (column), y=2 (row)
    for encoding in MapEncoding:
        decoded = decode_map(encode_map(grid, CATS, encoding))
        assert np.argwhere(decoded).tolist() == [[1, 2, 5]]


def test_uint8_keeps_confidences_to_a_255th() -> None:
    grid = np.random.default_rng(0).random((2, 5, 7)).astype(np.float32)
    decoded = decode_map(encode_map(grid, ["obstacle", "Mug"], "uint8-b64"))
    assert np.abs(decoded - grid).max() <= 0.5 / 255 + 1e-6


def test_bits_threshold_at_one_half() -> None:
    grid = np.array([[[0.49, 0.5, 0.51, 1.0]]], dtype=np.float32)
    assert decode_map(encode_map(grid, ["Mug"], "bits-b64")).tolist() == [[[0, 1, 1, 1]]]


def test_wrong_byte_count_names_both_sizes() -> None:
    grid = _binary(3, 20, 20, 1)
    as_uint8 = encode_map(grid, CATS, "uint8-b64")
    lying = as_uint8.model_copy(update={"encoding": MapEncoding.BITS_B64})
    with pytest.raises(MapDecodeError) as info:
        decode_map(lying)
    assert str(info.value) == (
        "data holds 1200 bytes after base64 decoding; bits-b64 of 3x20x20 needs 150"
    )
    as_bits = encode_map(grid, CATS, "bits-b64")
    with pytest.raises(MapDecodeError, match="uint8-b64 of 3x20x20 needs 1200"):
        decode_map(as_bits.model_copy(update={"encoding": MapEncoding.UINT8_B64}))


def test_declared_height_that_does_not_match_data() -> None:
    m = encode_map(_binary(1, 4, 4, 2), ["Mug"], "uint8-b64")
    with pytest.raises(MapDecodeError, match=r"holds 16 bytes.*1x5x4 needs 20"):
        decode_map(m.model_copy(update={"height": 5}))


def test_padding_bits_must_be_zero() -> None:
    # 1x1x3 = 3 cells -> 1 byte, 5 padding bits.
    m = SemanticMap(
        categories=["Mug"], height=1, width=3, encoding="bits-b64",
        data=base64.b64encode(bytes([0b10100001])).decode(),
    )  # fmt: skip
    with pytest.raises(MapDecodeError, match="padding bits"):
        decode_map(m)


def test_invalid_base64() -> None:
    m = SemanticMap(categories=["Mug"], height=2, width=2, encoding="uint8-b64", data="@@@@")
    with pytest.raises(MapDecodeError, match="not valid base64"):
        decode_map(m)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ([[[0.0, 1.0]]] * 2, "data holds 2 channels; the map declares 1 categories"),
        ([[[0.0, 1.0], [1.0, 0.0]]], r"data\[0\] holds 2 rows; height is 1"),
        ([[[0.0, 1.0, 0.0]]], r"data\[0\]\[0\] holds 3 values; width is 2"),
        ([[[0.0, float("nan")]]], r"non-finite value at index \(0, 0, 1\)"),
        ([[[0.0, 1.5]]], r"holds 1.5 at index \(0, 0, 1\); values must be in \[0, 1\]"),
        ([[[-0.25, 1.0]]], r"holds -0.25 at index \(0, 0, 0\)"),
    ],
)
def test_list_maps_name_the_first_bad_place(data: list[list[list[float]]], message: str) -> None:
    m = SemanticMap(categories=["Mug"], height=1, width=2, encoding="list", data=data)
    with pytest.raises(MapDecodeError, match=message):
        decode_map(m)


def test_data_type_must_match_encoding() -> None:
    m = SemanticMap(categories=["Mug"], height=1, width=1, encoding="list", data="AA==")
    with pytest.raises(MapDecodeError, match="needs data as nested lists"):
        decode_map(m)
    m = SemanticMap(categories=["Mug"], height=1, width=1, encoding="bits-b64", data=[[[1.0]]])
    with pytest.raises(MapDecodeError, match="needs data as a base64 string"):
        decode_map(m)


def test_encode_rejects_bad_arrays() -> None:
    with pytest.raises(MapEncodeError, match=r"must be \(C, H, W\)"):
        encode_map(np.zeros((4, 4)), ["Mug"])
    with pytest.raises(MapEncodeError, match="2 channels but 1 categories"):
        encode_map(np.zeros((2, 4, 4)), ["Mug"])
    with pytest.raises(MapEncodeError, match="values must be in"):
        encode_map(np.full((1, 2, 2), 2.0), ["Mug"])


def test_unknown_category_is_rejected_by_the_schema() -> None:
    with pytest.raises(ValueError, match="'Fridgee' is neither a map channel"):
        encode_map(np.zeros((1, 2, 2)), ["Fridgee"])


@pytest.mark.parametrize("encoding", list(HeatmapEncoding))
def test_heatmap_round_trip(encoding: HeatmapEncoding) -> None:
    heat = np.random.default_rng(3).random((7, 5)).astype(np.float32)
    back = decode_heatmap(encode_heatmap(heat, encoding))
    assert back.shape == (7, 5)
    tolerance = 1e-3 if encoding is HeatmapEncoding.FLOAT16_B64 else 1e-7
    np.testing.assert_allclose(back, heat, atol=tolerance)


def test_float16_heatmaps_are_numpys_float16_bits() -> None:
    """The fast float16 path (values below 2**-14 as subnormal patterns) gives numpy's bits:
    at every rounding boundary of the subnormal range, around the smallest normal, and on
    random values across [0, 1] and below 2**-14."""
    unit = np.float32(2.0**-24)  # the smallest float16 subnormal
    k = np.arange(0, 1025, dtype=np.float32)
    exact, halfway = k * unit, (k + np.float32(0.5)) * unit  # ties round to the even pattern
    edges = np.concatenate([exact, halfway])
    around = np.concatenate(
        [edges, np.nextafter(edges, np.float32(0)), np.nextafter(edges, np.float32(1))]
    )
    rng = np.random.default_rng(7)
    values = np.concatenate(
        [
            around,
            rng.random(200_000, dtype=np.float32),
            rng.random(200_000, dtype=np.float32) * np.float32(2.0**-14),
            np.float32(2.0) ** -rng.uniform(0, 40, 100_000).astype(np.float32),
            np.array([0.0, -0.0, 1.0, 2.0**-14, 2.0**-25, 2.0**-26], dtype=np.float32),
        ]
    ).astype(np.float32)
    values = np.clip(values, np.float32(0), np.float32(1))
    values[-5] = -0.0  # clip keeps a -0.0 it is given; make sure one is there
    want = base64.b64encode(values.astype("<f2").tobytes()).decode("ascii")
    assert encode_heatmap(values.reshape(1, -1)).data == want
    normal_only = rng.random((6, 6), dtype=np.float32) * np.float32(0.5) + np.float32(0.5)
    want = base64.b64encode(normal_only.astype("<f2").tobytes()).decode("ascii")
    assert encode_heatmap(normal_only).data == want


def test_heatmap_errors() -> None:
    h = encode_heatmap(np.zeros((3, 3), dtype=np.float32))
    with pytest.raises(MapDecodeError, match=r"holds 18 bytes.*float16-b64 of 4x3 needs 24"):
        decode_heatmap(h.model_copy(update={"height": 4}))
    with pytest.raises(MapEncodeError, match=r"must be \(H, W\)"):
        encode_heatmap(np.zeros((1, 3, 3)))
