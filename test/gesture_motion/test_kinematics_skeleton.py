"""Skeleton maps: shipped YAMLs fit the real samples, auto-detection, and errors naming file and joint."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from gesture_motion.bvh import BvhMotion, read_bvh
from gesture_motion.skeleton import (
    DEFAULT_WEIGHTS,
    REPORT_JOINTS,
    MissingJointError,
    SkeletonMap,
    SkeletonMapError,
    available_skeleton_maps,
    detect_skeleton_map,
    load_skeleton_map,
)


@pytest.fixture(scope="module")
def genea(mocap_dir: Path) -> BvhMotion:
    return read_bvh(mocap_dir / "genea2023_sample1.bvh")


@pytest.fixture(scope="module")
def mocapbank(mocap_dir: Path) -> BvhMotion:
    return read_bvh(mocap_dir / "mocapbank_sample.bvh")


def test_shipped_maps_load_by_name_and_by_path() -> None:
    assert {"genea2023", "mocapbank"} <= set(available_skeleton_maps())
    genea = load_skeleton_map("genea2023")
    assert genea.name == "genea2023" and genea.scale_to_metres == pytest.approx(0.01)
    assert load_skeleton_map(Path(genea.source)).joints == genea.joints
    # weights follow the report's ordering: trunk above limbs, hands/feet lowest
    w = {name: m.weight for name, m in genea.joints.items()}
    assert w["pelvis"] >= w["abdomen"] > w["left_shoulder"] > w["left_elbow"] > w["left_wrist"]
    assert w["left_foot"] < w["left_knee"] < w["left_hip"]


@pytest.mark.parametrize(("fixture", "name"), [("genea", "genea2023"), ("mocapbank", "mocapbank")])
def test_maps_resolve_all_report_joints_on_the_samples(
    request: pytest.FixtureRequest, fixture: str, name: str
) -> None:
    motion: BvhMotion = request.getfixturevalue(fixture)
    resolved = load_skeleton_map(name).resolve(motion)
    assert resolved.joint_names == REPORT_JOINTS
    assert resolved.missing_optional == ()
    assert set(resolved.point_indices) == {"left_hand", "right_hand", "head"}
    # every relative_to joint is an ancestor of its joint (checked by resolve) and not the joint itself
    assert np.all(resolved.joint_indices != resolved.relative_indices)


def test_detection_picks_the_fitting_map(genea: BvhMotion, mocapbank: BvhMotion) -> None:
    assert detect_skeleton_map(genea).name == "genea2023"
    assert detect_skeleton_map(mocapbank).name == "mocapbank"


def _upper_body_only(motion: BvhMotion) -> BvhMotion:
    """The motion with the leg joints renamed away, like an upper-body capture."""
    names = [n + "_gone" if n in ("LeftHip", "LeftKnee", "LeftAnkle") else n for n in motion.joint_names]
    return BvhMotion(names, motion.parents, motion.offsets, motion.channels, motion.frame_time, motion.frames,
                     motion.end_site_parents, motion.end_site_offsets, "upper_body.bvh")


def test_optional_joints_may_be_absent(mocapbank: BvhMotion) -> None:
    motion = _upper_body_only(mocapbank)
    resolved = load_skeleton_map("mocapbank").resolve(motion)
    assert "left_knee" not in resolved.joint_names and "right_knee" in resolved.joint_names
    assert resolved.missing_optional == ("left_foot", "left_hip", "left_knee")
    assert len(resolved.weights) == len(resolved.joint_names) == 12
    assert detect_skeleton_map(motion).name == "mocapbank"  # detection tolerates missing legs


def test_missing_required_joint_in_bvh_names_map_joint_and_available_names(mocapbank: BvhMotion) -> None:
    names = ["LeftHand" if n == "LeftWrist" else n for n in mocapbank.joint_names]
    motion = BvhMotion(names, mocapbank.parents, mocapbank.offsets, mocapbank.channels, mocapbank.frame_time,
                       mocapbank.frames, source="renamed.bvh")
    skeleton = load_skeleton_map("mocapbank")
    with pytest.raises(MissingJointError) as info:
        skeleton.resolve(motion)
    message = str(info.value)
    assert skeleton.source in message and "renamed.bvh" in message
    assert "left_wrist -> 'LeftWrist'" in message and "left_hand -> 'LeftWrist'" in message
    assert "LeftHand" in message  # the available names are listed
    with pytest.raises(MissingJointError, match=r"no skeleton map fits renamed\.bvh"):
        detect_skeleton_map(motion)


def _yaml(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "custom.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _minimal() -> dict:
    joints = {name: {"bvh": name.title()} for name in REPORT_JOINTS if "hip" not in name
              and "knee" not in name and "foot" not in name}
    return {"name": "custom", "scale_to_metres": 1.0, "joints": joints,
            "points": {"left_hand": "LH", "right_hand": "RH"}}


def test_custom_yaml_defaults(tmp_path: Path) -> None:
    skeleton = load_skeleton_map(_yaml(tmp_path, _minimal()))
    assert skeleton.joints["neck"].weight == DEFAULT_WEIGHTS["neck"]
    assert skeleton.joints["neck"].relative_to is None
    assert "left_hip" not in skeleton.joints


def test_yaml_missing_a_required_joint(tmp_path: Path) -> None:
    data = _minimal()
    del data["joints"]["right_elbow"]
    path = _yaml(tmp_path, data)
    with pytest.raises(MissingJointError, match=r"custom\.yaml: required report joints \['right_elbow'\]"):
        load_skeleton_map(path)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["joints"].update(elbow={"bvh": "X"}), "joints.elbow is not a report joint"),
        (lambda d: d["joints"]["neck"].update(weight=-1), "joints.neck.weight must be a non-negative"),
        (lambda d: d.update(scale_to_metres="cm"), "scale_to_metres' must be a positive number"),
        (lambda d: d["points"].update(nose="N"), "points.nose is not a report point"),
        (lambda d: d["joints"]["neck"].update(bone="N"), "joints.neck has unknown keys"),
    ],
)
def test_malformed_yaml_fields(tmp_path: Path, change, message: str) -> None:  # type: ignore[no-untyped-def]
    data = _minimal()
    change(data)
    with pytest.raises(SkeletonMapError, match=message):
        load_skeleton_map(_yaml(tmp_path, data))


def test_unknown_shipped_name_lists_the_available_ones() -> None:
    with pytest.raises(SkeletonMapError, match=r"available: .*genea2023"):
        load_skeleton_map("trinity_v9")


def test_relative_to_must_be_an_ancestor(mocapbank: BvhMotion) -> None:
    data = yaml.safe_load(Path(load_skeleton_map("mocapbank").source).read_text())
    data["joints"]["left_elbow"]["relative_to"] = "RightShoulder"
    with pytest.raises(SkeletonMapError, match="not an ancestor"):
        SkeletonMap.from_dict(data, "bad.yaml").resolve(mocapbank)
