"""Fuzzing the BVH reader at scale with hypothesis (slow: run with ``-m slow``).

Mutations of the shipped clips (spans cut, duplicated, replaced by hostile tokens or random text)
must load or raise a one-line ``BVHError``; nothing else, and quickly.
"""

from __future__ import annotations

import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from robustness_catalogue import DATA

from retarget.errors import BVHError
from retarget.mocap.bvh import parse_bvh

HOSTILE = st.sampled_from(
    [
        "nan",
        "inf",
        "1e999",
        "1e300",
        "{",
        "}",
        "End Site",
        "JOINT",
        "ROOT x",
        "MOTION",
        "HIERARCHY",
        "CHANNELS 6",
        "OFFSET",
        "Frames: 99999999999",
        "Frame Time: 0",
        "Xrotation",
        "\u00a0",
        "\x00",
        "\n",
        "-",
        "1_0",
    ]
)
#: Mutated inputs tried in one run (about 50 s on 2 cores).
EXAMPLES = 10_000


def _seeds() -> list[str]:
    texts = []
    for path in sorted(DATA.rglob("*.bvh")):
        text = path.read_text(encoding="utf-8")
        head, _, motion = text.replace("\r\n", "\n").partition("MOTION\n")
        lines = motion.split("\n")
        texts.append(f"{head}MOTION\nFrames: 3\n{lines[1]}\n" + "\n".join(lines[2:5]) + "\n")
    return texts


SEEDS = _seeds()


@st.composite
def mutated(draw: st.DrawFn) -> str:
    text = draw(st.sampled_from(SEEDS))
    for _ in range(draw(st.integers(1, 4))):
        a = draw(st.integers(0, len(text)))
        b = draw(st.integers(a, min(len(text), a + 300)))
        replacement = draw(
            st.one_of(st.just(""), HOSTILE, st.text(max_size=6), st.just(text[a:b] * 2))
        )
        text = text[:a] + replacement + text[b:]
    return text


@pytest.mark.slow
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(text=mutated())
def test_mutated_clips_load_or_raise_one_line_bvh_error(text: str) -> None:
    start = time.perf_counter()
    try:
        clip = parse_bvh(text, "fuzz.bvh")
    except BVHError as error:
        assert "\n" not in str(error)
        assert str(error).startswith("fuzz.bvh")
    else:
        assert clip.channel_values.shape == (clip.frame_count, clip.channel_count)
    assert time.perf_counter() - start < 2.0
