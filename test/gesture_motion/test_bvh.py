"""BVH reader/writer: the shared real samples, round trips, and errors that name file and line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gesture_motion.bvh import BvhFormatError, BvhMotion, format_bvh, parse_bvh, read_bvh, write_bvh

SAMPLES = {
    # file: (joints, channels, frames, frame time)
    "genea2023_sample1.bvh": (83, 498, 759, 0.03333),
    "genea2023_sample2.bvh": (83, 498, 941, 0.03333),
    "mocapbank_sample.bvh": (19, 60, 455, 0.033333),
}

TINY = """HIERARCHY
ROOT hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
\tJOINT arm
\t{
\t\tOFFSET 0 1 0
\t\tCHANNELS 3 Yrotation Zrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 1 0 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.1
0 0 0 0 0 0 0 0 0
1 2 3 10 20 30 40 50 60
"""


@pytest.fixture(scope="module")
def samples(mocap_dir: Path) -> dict[str, BvhMotion]:
    return {name: read_bvh(mocap_dir / name) for name in SAMPLES}


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_reads_shared_samples(samples: dict[str, BvhMotion], name: str) -> None:
    motion = samples[name]
    joints, channels, frames, frame_time = SAMPLES[name]
    assert (motion.n_joints, motion.n_channels, motion.n_frames) == (joints, channels, frames)
    assert motion.frame_time == pytest.approx(frame_time)
    assert motion.parents[0] == -1 and np.all(motion.parents[1:] >= 0)
    assert np.all(np.isfinite(motion.frames))


def test_channel_layouts(samples: dict[str, BvhMotion]) -> None:
    genea = samples["genea2023_sample1.bvh"]
    six_zxy = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
    assert all(c == six_zxy for c in genea.channels)
    assert genea.joint_names[:3] == ["body_world", "b_root", "b_spine0"]
    mocapbank = samples["mocapbank_sample.bvh"]
    assert mocapbank.channels[0] == six_zxy
    assert all(c == ("Zrotation", "Xrotation", "Yrotation") for c in mocapbank.channels[1:])
    assert len(mocapbank.end_site_parents) == 5
    # the columns of one joint are where its channels are declared
    wrist = mocapbank.joint_index("LeftWrist")
    np.testing.assert_array_equal(
        mocapbank.joint_channels("LeftWrist"),
        mocapbank.frames[:, mocapbank.channel_starts[wrist] : mocapbank.channel_starts[wrist] + 3],
    )


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_round_trip_of_shared_samples(samples: dict[str, BvhMotion], name: str, tmp_path: Path) -> None:
    motion = samples[name]
    write_bvh(motion, tmp_path / name)
    again = read_bvh(tmp_path / name)
    assert again.joint_names == motion.joint_names
    assert again.channels == motion.channels
    np.testing.assert_array_equal(again.parents, motion.parents)
    np.testing.assert_allclose(again.offsets, motion.offsets, atol=1e-6)
    np.testing.assert_allclose(again.frames, motion.frames, atol=1e-6)
    assert again.end_site_parents == motion.end_site_parents
    np.testing.assert_allclose(again.end_site_offsets, motion.end_site_offsets, atol=1e-6)
    assert again.frame_time == pytest.approx(motion.frame_time, rel=1e-9)


def test_any_rotation_order_and_channel_count_round_trip() -> None:
    motion = parse_bvh(TINY, "tiny.bvh")
    assert motion.channels == [
        ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"),
        ("Yrotation", "Zrotation", "Xrotation"),
    ]
    np.testing.assert_array_equal(motion.joint_channels("arm")[1], [40, 50, 60])
    np.testing.assert_array_equal(motion.end_site_offsets, [[1, 0, 0]])
    again = parse_bvh(format_bvh(motion, precision=3))
    np.testing.assert_array_equal(again.frames, motion.frames)
    assert again.channels == motion.channels


def test_writer_rejects_joints_out_of_depth_first_order() -> None:
    motion = BvhMotion(
        joint_names=["root", "a", "b", "a_child"],
        parents=np.array([-1, 0, 0, 1]),
        offsets=np.zeros((4, 3)),
        channels=[("Zrotation", "Xrotation", "Yrotation")] * 4,
        frame_time=0.1,
        frames=np.zeros((1, 12)),
    )
    with pytest.raises(ValueError, match="depth-first"):
        format_bvh(motion)


def _error(text: str) -> BvhFormatError:
    with pytest.raises(BvhFormatError) as info:
        parse_bvh(text, "broken.bvh")
    return info.value


def test_truncated_file_names_line_and_frame_count() -> None:
    err = _error(TINY.rsplit("\n", 2)[0] + "\n")  # last frame line cut off
    assert err.source == "broken.bvh" and err.line == 19
    assert "2 frame lines" in str(err) and "truncated" in str(err)


def test_truncated_hierarchy() -> None:
    err = _error(TINY[: TINY.index("\tJOINT arm")])
    assert "end of file" in str(err) and "broken.bvh" in str(err)


def test_wrong_channel_count_in_a_frame() -> None:
    err = _error(TINY.replace("1 2 3 10 20 30 40 50 60", "1 2 3 10 20 30 40 50"))
    assert err.line == 20
    assert "9 channel values in frame 1" in str(err) and "got 8" in str(err)


def test_non_numeric_value() -> None:
    err = _error(TINY.replace("40 50 60", "40 abc 60"))
    assert err.line == 20 and "'abc'" in str(err)


def test_missing_motion_section() -> None:
    err = _error(TINY[: TINY.index("MOTION")])
    assert "'MOTION'" in str(err) and "end of file" in str(err)


@pytest.mark.parametrize(
    ("old", "new", "line", "expected"),
    [
        ("CHANNELS 3 Yrotation", "CHANNELS 4 Yrotation", 9, "channel count (3 or 6)"),
        ("Zrotation Xrotation\n", "Zrotation Qrotation\n", 9, "channel name"),
        ("OFFSET 0 1 0", "OFFSET 0 one 0", 8, "OFFSET y value"),
        ("Frame Time: 0.1", "Frame Time: fast", 18, "frame time"),
        ("Frames: 2", "Frames: 3", 20, "3 frame lines"),
    ],
)
def test_malformed_fields(old: str, new: str, line: int, expected: str) -> None:
    assert old in TINY
    err = _error(TINY.replace(old, new))
    assert err.line == line, str(err)
    assert expected in str(err)


def test_read_bvh_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "cut.bvh"
    path.write_text(TINY[: TINY.index("MOTION")])
    with pytest.raises(BvhFormatError, match=str(path)):
        read_bvh(path)


def test_motion_rejects_invalid_channel_lists() -> None:
    with pytest.raises(ValueError, match="joint root has channels"):
        BvhMotion(
            joint_names=["root"],
            parents=np.array([-1]),
            offsets=np.zeros((1, 3)),
            channels=[("Zrotation", "Xrotation")],
            frame_time=0.1,
            frames=np.zeros((1, 2)),
        )


def test_mutated_files_either_parse_or_raise_bvh_format_error() -> None:
    """Deleting, duplicating or corrupting any token never escapes as another exception type."""
    rng = np.random.default_rng(7)
    tokens = TINY.replace("\n", " \n ").split(" ")
    outcomes = {"parsed": 0, "rejected": 0}
    for _ in range(300):
        mutated = list(tokens)
        k = int(rng.integers(len(mutated)))
        action = rng.integers(3)
        if action == 0:
            del mutated[k]
        elif action == 1:
            mutated.insert(k, mutated[k])
        else:
            mutated[k] = str(rng.choice(["x", "{", "}", "-1", "1e400", "JOINT", "End", "nan"]))
        try:
            parse_bvh(" ".join(mutated), "mutated.bvh")
            outcomes["parsed"] += 1
        except BvhFormatError as err:
            assert str(err).startswith("mutated.bvh")
            outcomes["rejected"] += 1
    assert outcomes["rejected"] > 100
