"""BVH import: hierarchy, channel orders, T-pose handling and bad-input errors."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mocap_preprocessor_node.bvh import is_artificial_tpose, load_bvh, parse_bvh_text
from mocap_preprocessor_node.errors import MocapError
from mocap_preprocessor_node.testing import skeleton_names, walking_bvh_rotations, write_bvh


def _write(tmp_path, text, name="x.bvh"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_parse_hierarchy_and_channels(tmp_path):
    rots, _ = walking_bvh_rotations(50)
    text = write_bvh(rots, 50, rate=50.0, order="XYZ")
    parsed = parse_bvh_text(text)
    assert list(parsed["names"]) == skeleton_names()
    assert parsed["parents"][0] == -1
    assert parsed["names"][parsed["parents"][parsed["names"].index("LeftLeg")]] == "LeftUpLeg"
    assert parsed["data"].shape == (50, 6 + 3 * (len(skeleton_names()) - 1))
    assert parsed["channels"][1] == ["Xrotation", "Yrotation", "Zrotation"]
    m = load_bvh(_write(tmp_path, text))
    assert m.frame_rate == 50.0 and m.n_frames == 50


@pytest.mark.parametrize("order", ["ZXY", "XYZ", "YZX", "ZYX"])
def test_forward_kinematics_is_independent_of_rotation_order(tmp_path, order):
    """The same motion written with different channel orders gives the same global poses."""
    rots, _ = walking_bvh_rotations(40)
    rots["Hips"] = Rotation.from_euler("yxz", np.column_stack(
        [np.linspace(0, 0.5, 40), 0.1 * np.ones(40), np.zeros(40)]))
    ref = load_bvh(_write(tmp_path, write_bvh(rots, 40, order="ZYX"), "ref.bvh"))
    m = load_bvh(_write(tmp_path, write_bvh(rots, 40, order=order)))
    np.testing.assert_allclose(m.positions, ref.positions, atol=1e-3)
    # the knee of a flexed leg really sits in front of / behind the hip as written
    li = m.index("LeftFoot")
    assert np.ptp(m.positions[:, li, 2]) > 5.0


def test_artificial_tpose_frame_is_dropped(tmp_path):
    rots, _ = walking_bvh_rotations(30)
    text = write_bvh(rots, 30, tpose_frame=True)
    assert is_artificial_tpose(parse_bvh_text(text))
    m = load_bvh(_write(tmp_path, text))
    assert m.n_frames == 30 and m.first_frame == 1
    assert load_bvh(_write(tmp_path, text, "k.bvh"), drop_tpose=False).n_frames == 31
    assert not is_artificial_tpose(parse_bvh_text(write_bvh(rots, 30)))


def test_truncated_file_names_frame(tmp_path):
    rots, _ = walking_bvh_rotations(30)
    text = write_bvh(rots, 30)
    lines = text.splitlines()
    cut = "\n".join(lines[:-5]) + "\n"  # five frames missing
    with pytest.raises(MocapError) as e:
        load_bvh(_write(tmp_path, cut))
    assert e.value.step == "import" and e.value.frame == 25 and "truncated" in str(e.value)
    assert "x.bvh" in str(e.value)


def test_truncated_mid_line_names_frame(tmp_path):
    rots, _ = walking_bvh_rotations(30)
    text = write_bvh(rots, 30)
    cut = text[: len(text) - len(text.splitlines()[-1]) // 2 - 1]  # last line cut in half
    with pytest.raises(MocapError) as e:
        load_bvh(_write(tmp_path, cut))
    assert e.value.frame == 29 and "channels" in str(e.value)


def test_wrong_channel_count_in_hierarchy(tmp_path):
    rots, _ = walking_bvh_rotations(10)
    text = write_bvh(rots, 10).replace("CHANNELS 3 Zrotation Xrotation Yrotation",
                                       "CHANNELS 4 Zrotation Xrotation Yrotation", 1)
    with pytest.raises(MocapError, match="unknown channel"):
        load_bvh(_write(tmp_path, text))


def test_nan_frame_is_reported(tmp_path):
    rots, _ = walking_bvh_rotations(10)
    lines = write_bvh(rots, 10).splitlines()
    k = lines.index("MOTION") + 3 + 4  # frame 4
    vals = lines[k].split()
    vals[7] = "nan"
    lines[k] = " ".join(vals)
    with pytest.raises(MocapError) as e:
        load_bvh(_write(tmp_path, "\n".join(lines)))
    assert e.value.frame == 4 and "NaN" in str(e.value)


@pytest.mark.parametrize("mutate,match", [
    (lambda t: t.replace("HIERARCHY", "HIERARCH", 1), "not a BVH"),
    (lambda t: t.split("MOTION")[0], "no MOTION"),
    (lambda t: t.replace("Frame Time:", "Frame Tim:"), "Frame Time"),
    (lambda t: t.replace("OFFSET 0.00000 -42.00000", "OFFSET zero -42.00000", 1), "not a number"),
    (lambda t: t.rsplit("}", 1)[0] + t.rsplit("}", 1)[1].replace("MOTION", "{\nMOTION"), "brace|'{'"),
])
def test_malformed_hierarchy(tmp_path, mutate, match):
    rots, _ = walking_bvh_rotations(10)
    with pytest.raises(MocapError, match=match):
        load_bvh(_write(tmp_path, mutate(write_bvh(rots, 10))))


@pytest.mark.shared_data
def test_cmu_files_load(shared_dir):
    for name, frames in (("35_04", 434), ("35_29", 498)):
        m = load_bvh(shared_dir / "mocap/cmu" / f"{name}.bvh")
        assert m.frame_rate == 120.0
        assert m.n_frames == frames - 1 and m.first_frame == 1   # T-pose frame 0 dropped
        assert len(m.segment_names) == 31
        # Y is up: the head is ~1.5 m (≈ 27 units) above the feet while walking
        h, f = m.index("Head"), m.index("LeftFoot")
        assert np.all(m.positions[:, h, 1] - m.positions[:, f, 1] > 20)
