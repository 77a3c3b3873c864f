from __future__ import annotations

import numpy as np
import pytest
import torch

from addressee.data.augment import SWAPPED_KEYPOINTS, add_flipped, flip_faces, flip_poses
from addressee.data.store import SequenceStore
from addressee.models.transform import IMAGENET_MEAN, IMAGENET_STD, sharpen, shift_poses, transform_faces


def random_poses(rng, shape=(4, 10, 18, 3)) -> np.ndarray:
    poses = rng.uniform(-0.9, 0.9, shape).astype(np.float32)
    poses[..., 2] = rng.uniform(0.2, 1, shape[:-1])
    missed = rng.random(shape[:-1]) < 0.3
    poses[missed] = 0.0
    return poses


@pytest.mark.parametrize("swap", [True, False])
def test_flip_twice_is_identity(swap):
    rng = np.random.default_rng(0)
    poses = random_poses(rng)
    faces = rng.integers(0, 256, (4, 10, 50, 50, 3), dtype=np.uint8)
    np.testing.assert_array_equal(flip_poses(flip_poses(poses, swap), swap), poses)
    np.testing.assert_array_equal(flip_faces(flip_faces(faces)), faces)
    assert not np.array_equal(flip_faces(faces), faces)


def test_flip_mirrors_x_and_swaps_keypoints_only_when_asked():
    rng = np.random.default_rng(1)
    poses = random_poses(rng, (18, 3))
    swapped, plain = flip_poses(poses, True), flip_poses(poses, False)
    detected = poses[:, 2] > 0
    np.testing.assert_array_equal(plain[detected, 0], -poses[detected, 0])
    np.testing.assert_array_equal(plain[~detected], poses[~detected])  # undetected stays (0, 0, 0)
    np.testing.assert_array_equal(plain[:, 1:], poses[:, 1:])
    for a, b in SWAPPED_KEYPOINTS:
        np.testing.assert_array_equal(swapped[a], plain[b])
        np.testing.assert_array_equal(swapped[b], plain[a])
    np.testing.assert_array_equal(swapped[[0, 1]], plain[[0, 1]])  # nose and neck have no twin


def test_add_flipped_on_store(tiny_store):
    store = SequenceStore(tiny_store)
    slot = store.slots[0]
    table = slot.frames
    original = table[~table["flipped"]]
    copies = table[table["flipped"]]
    lr = original[original["addressee"].isin(["LEFT", "RIGHT"])]
    assert len(copies) == len(lr) > 0
    # the stored copy is the flip of its source, label swapped, with its own utterance ids
    src_rows = lr.index.to_numpy()
    dst_rows = copies.index.to_numpy()
    np.testing.assert_array_equal(np.asarray(slot.poses)[dst_rows], flip_poses(np.asarray(slot.poses)[src_rows], True))
    np.testing.assert_array_equal(np.asarray(slot.faces)[dst_rows], flip_faces(np.asarray(slot.faces)[src_rows]))
    assert (copies["addressee"].to_numpy() != lr["addressee"].to_numpy()).all()
    assert not set(copies["utterance"]) & set(original["utterance"])
    assert "ROBOT" not in set(copies["addressee"]) and "GROUP" not in set(copies["addressee"])
    # flipping again adds nothing: copies are never flipped twice
    assert add_flipped(slot).n_sequences == slot.n_sequences


def test_pose_shift_one_offset_per_sequence_and_inside_range():
    rng = np.random.default_rng(2)
    poses = torch.from_numpy(random_poses(rng, (64, 10, 18, 3)))
    poses[0, :, :, 0] = torch.where(poses[0, :, :, 2] > 0, 0.99, 0.0)  # no room to move right
    torch.manual_seed(0)
    shifted = shift_poses(poses)
    detected = poses[..., 2] > 0
    assert shifted[..., 0].abs().max() <= 1.0
    delta = shifted[..., 0] - poses[..., 0]
    for b in range(len(poses)):
        moved = delta[b][detected[b]]
        assert torch.allclose(moved, moved[0].expand_as(moved), atol=1e-6)
    assert torch.equal(shifted[~detected], poses[~detected])
    torch.testing.assert_close(shifted[..., 1:], poses[..., 1:])
    assert delta[0][detected[0]][0] <= 0.01
    assert delta[detected].abs().mean() > 0.05  # it really moves


def test_transform_faces_eval_is_resize_and_normalise():
    faces = torch.full((2, 10, 50, 50, 3), 128, dtype=torch.uint8)
    out = transform_faces(faces, train=False)
    assert out.shape == (2, 10, 3, 160, 160) and out.dtype == torch.float32
    expected = (128 / 255 - torch.tensor(IMAGENET_MEAN)) / torch.tensor(IMAGENET_STD)
    torch.testing.assert_close(out[0, 0, :, 80, 80], expected)
    assert torch.equal(transform_faces(faces, train=False), out)


def test_transform_faces_train_inverts_some_images():
    faces = torch.zeros((50, 10, 50, 50, 3), dtype=torch.uint8)
    torch.manual_seed(0)
    out = transform_faces(faces, train=True, invert_p=0.1, sharpness_p=0.0)
    inverted = out[:, :, 0, 80, 80] > 0  # an inverted black image is white
    assert 0.05 < inverted.float().mean() < 0.15  # p = 0.1, per image


def test_fast_face_transform_equals_the_spec_order():
    """resize → invert → sharpen → normalise, done naively, must equal the reordered implementation."""
    import torch.nn.functional as F

    faces = torch.randint(0, 256, (4, 10, 50, 50, 3), dtype=torch.uint8)
    fast = transform_faces(faces, True, invert_p=0.5, sharpness_p=0.5, generator=torch.Generator().manual_seed(3))
    draw = torch.rand(2, 40, generator=torch.Generator().manual_seed(3))
    images = faces.reshape(40, 50, 50, 3).permute(0, 3, 1, 2).float() / 255
    images = F.interpolate(images, size=(160, 160), mode="bilinear", align_corners=False)
    images = torch.where((draw[0] < 0.5)[:, None, None, None], 1 - images, images)
    images = torch.where((draw[1] < 0.5)[:, None, None, None], sharpen(images, 2.0), images)
    mean, std = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)
    torch.testing.assert_close(fast, ((images - mean) / std).reshape(4, 10, 3, 160, 160), atol=1e-5, rtol=0)
    assert (draw[1] < 0.5).any() and (draw[0] < 0.5).any()  # both paths were exercised


def test_sharpen_matches_the_torchvision_kernel():
    import torch.nn.functional as F

    images = torch.rand(3, 3, 20, 20, generator=torch.Generator().manual_seed(0))
    kernel = torch.ones(3, 3)
    kernel[1, 1] = 5.0
    smooth = images.clone()
    smooth[..., 1:-1, 1:-1] = F.conv2d(images, (kernel / 13).expand(3, 1, 3, 3), groups=3)
    torch.testing.assert_close(sharpen(images, 2.0), (2 * images - smooth).clamp(0, 1))
