"""The follow-up models' face augmentation (addressee/models/image_ops.py, transform50.py): each op against a
hand formula, PIL (the library torchvision's PIL path calls; Pillow is installed with matplotlib) or an
unbatched reference, the random draws, and FaceTransform50's two modes."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from PIL import Image, ImageEnhance

from addressee.models.image_ops import (
    adjust_brightness,
    adjust_contrast,
    adjust_hue,
    adjust_saturation,
    blur,
    color_jitter,
    gaussian_blur,
    hsv_to_rgb,
    jitter,
    random_rotation,
    rgb_to_hsv,
    rotate,
)
from addressee.models.transform import shift_poses
from addressee.models.transform50 import FACE_MEAN, FACE_STD, FaceTransform50, transform_faces50


@pytest.fixture(autouse=True)
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def images(n: int = 6, seed: int = 0, size: int = 50) -> torch.Tensor:
    return torch.rand(n, 3, size, size, generator=torch.Generator().manual_seed(seed))


def uint8_image(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (50, 50, 3), dtype=np.uint8)


def to_chw(image: np.ndarray) -> torch.Tensor:
    """uint8 [H, W, 3] → [1, 3, H, W] uint8."""
    return torch.from_numpy(image).permute(2, 0, 1)[None].contiguous()


def gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


# --- each op off ------------------------------------------------------------------------------------------------


def test_each_op_off_is_the_identity():
    x = images()
    assert torch.equal(random_rotation(x, 0.0, gen(0)), x)
    assert torch.equal(color_jitter(x, 0.0, 0.0, 0.0, 0.0, gen(0)), x)
    assert torch.equal(gaussian_blur(x, 1, (0.1, 0.8), gen(0)), x)
    ones, order = torch.ones(len(x)), torch.arange(4).repeat(len(x), 1)
    assert torch.equal(jitter(x, order, ones, ones, ones, None), x)  # factor 1: exact, clamps included
    assert torch.equal(rotate(x, torch.zeros(len(x))), x)
    # and on: every op changes the images
    assert not torch.allclose(random_rotation(x, 25.0, gen(0)), x)
    assert not torch.allclose(color_jitter(x, 0.2, 0.0, 0.0, 0.0, gen(0)), x)
    assert not torch.allclose(gaussian_blur(x, 7, (0.5, 0.8), gen(0)), x)


# --- rotation ---------------------------------------------------------------------------------------------------


def test_rotation_by_quarter_turns_is_rot90_counter_clockwise():
    x = images(3)
    ones = torch.ones(3)
    assert torch.equal(rotate(x, 90.0 * ones), torch.rot90(x, 1, dims=(2, 3)))
    assert torch.equal(rotate(x, -90.0 * ones), torch.rot90(x, -1, dims=(2, 3)))
    assert torch.equal(rotate(x, 180.0 * ones), torch.rot90(x, 2, dims=(2, 3)))
    # rot90 k=1 turns the top row into the left column, bottom-up: counter-clockwise on screen
    assert torch.equal(rotate(x, 90.0 * ones)[:, :, :, 0], x[:, :, 0, :].flip(-1))


@pytest.mark.parametrize("angle", [17.0, -17.0, 25.0, -24.5, 3.3, 90.0])
def test_rotation_matches_pil_rotate_nearest(angle):
    """The same pixels as PIL's rotate (what torchvision's RandomRotation calls on a PIL image), zeros outside.
    PIL computes the source coordinates in double, we in float32: a coordinate within ~1e-6 pixel of a pixel
    border can land in the neighbouring pixel (0.03 % of the pixels over 501 angles in [−25, 25]), so up to
    5 of the 2,500 pixels may differ."""
    image = uint8_image(1)
    expected = np.asarray(Image.fromarray(image).rotate(angle, resample=Image.Resampling.NEAREST))
    ours = rotate(to_chw(image), torch.tensor([angle]))[0].permute(1, 2, 0).numpy()
    assert ours.dtype == np.uint8
    assert not np.array_equal(expected, image)
    assert (ours != expected).any(axis=-1).sum() <= 5
    assert (ours[0, 0] == 0).all() or abs(angle) == 90.0  # a corner comes from outside the source


def test_random_rotation_draws_one_angle_per_image_in_range():
    x = images(32)
    out = random_rotation(x, 25.0, gen(3))
    angles = -25.0 + 50.0 * torch.rand(32, generator=gen(3))
    assert torch.equal(out, rotate(x, angles))
    assert angles.abs().max() <= 25.0 and angles.std() > 5.0
    with pytest.raises(ValueError):
        random_rotation(x, -1.0)


# --- colour jitter ----------------------------------------------------------------------------------------------


def gray(x: torch.Tensor) -> torch.Tensor:
    return (0.299 * x[:, 0] + 0.587 * x[:, 1] + 0.114 * x[:, 2])[:, None]


def test_brightness_contrast_saturation_hand_formulas():
    x = images(4)
    f = torch.tensor([0.0, 0.6, 1.0, 1.45])
    fv = f.view(-1, 1, 1, 1)
    torch.testing.assert_close(adjust_brightness(x, f), (fv * x).clamp(0, 1))
    mean = gray(x).mean(dim=(2, 3), keepdim=True)
    torch.testing.assert_close(adjust_contrast(x, f), (fv * x + (1 - fv) * mean).clamp(0, 1))
    torch.testing.assert_close(adjust_saturation(x, f), (fv * x + (1 - fv) * gray(x)).clamp(0, 1))
    # factor 0: black, the mean gray, the gray image
    assert torch.equal(adjust_brightness(x, f)[0], torch.zeros_like(x[0]))
    torch.testing.assert_close(adjust_contrast(x, f)[0], mean[0].expand(3, 50, 50))
    torch.testing.assert_close(adjust_saturation(x, f)[0], gray(x)[0].expand(3, 50, 50))


@pytest.mark.parametrize(
    "ours, enhancer",
    [
        (adjust_brightness, ImageEnhance.Brightness),
        (adjust_contrast, ImageEnhance.Contrast),
        (adjust_saturation, ImageEnhance.Color),
    ],
)
@pytest.mark.parametrize("factor", [0.6, 0.8, 1.2, 1.4])
def test_blends_match_pil_image_enhance(ours, enhancer, factor):
    """torchvision's PIL path is ImageEnhance: the same blend, but in uint8, truncated, with the gray image (and
    its mean) rounded first. So ours·255 − PIL lies in [0, 1) up to the gray rounding's (1 − factor)/2."""
    image = uint8_image(2)
    expected = np.asarray(enhancer(Image.fromarray(image)).enhance(factor)).astype(np.float64)
    out = ours(to_chw(image).float() / 255.0, torch.tensor([factor]))[0].permute(1, 2, 0).double().numpy() * 255.0
    slack = abs(1.0 - factor) / 2.0 + 1e-3
    assert (out - expected).min() >= -slack and (out - expected).max() <= 1.0 + slack
    assert np.abs(expected - image).mean() > 2.0  # the factor does something


def test_hsv_conversions_on_known_colours():
    rgb = torch.tensor([[1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [0.5, 0.25, 0.25], [0.3, 0.3, 0.3], [0, 0, 0]])
    hsv = torch.tensor([[0, 1, 1], [1 / 6, 1, 1], [1 / 3, 1, 1], [2 / 3, 1, 1], [0, 0.5, 0.5], [0, 0, 0.3], [0, 0, 0]])
    as_images = rgb.float().T[None, :, :, None]  # [1, 3, 7, 1]
    torch.testing.assert_close(rgb_to_hsv(as_images), hsv.float().T[None, :, :, None])
    torch.testing.assert_close(hsv_to_rgb(rgb_to_hsv(as_images)), as_images)


def test_hue_shift():
    x = images(5)
    torch.testing.assert_close(adjust_hue(x, torch.zeros(5)), x, atol=2e-6, rtol=0)
    red = torch.zeros(4, 3, 2, 2)
    red[:, 0] = 1.0
    out = adjust_hue(red, torch.tensor([0.5, -0.5, 1 / 3, -1 / 3]))[:, :, 0, 0]
    expected = torch.tensor([[0.0, 1.0, 1.0], [0.0, 1.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    torch.testing.assert_close(out, expected, atol=1e-6, rtol=0)  # cyan, cyan, green, blue
    gray_images = torch.full((2, 3, 4, 4), 0.3)
    assert torch.equal(adjust_hue(gray_images, torch.tensor([0.2, -0.4])), gray_images)
    # the batched shift equals the plain HSV round trip with the hue moved
    shifts = torch.tensor([0.5, -0.5, 0.135, -0.1, 0.37])
    hsv = rgb_to_hsv(x)
    reference = hsv_to_rgb(torch.cat((hsv[:, :1] + shifts.view(-1, 1, 1, 1), hsv[:, 1:]), dim=1))
    torch.testing.assert_close(adjust_hue(x, shifts), reference, atol=1e-5, rtol=0)
    assert (adjust_hue(x, shifts) - x).abs().max() > 0.3


def test_jitter_applies_the_ops_in_each_images_order():
    perms = torch.tensor(list(itertools.permutations(range(4))))  # all 24 orders
    x = images(24, seed=4)
    g = gen(5)
    b, c, s = (0.6 + 0.8 * torch.rand(24, generator=g) for _ in range(3))
    h = 0.27 * torch.rand(24, generator=g) - 0.135
    ops = (adjust_brightness, adjust_contrast, adjust_saturation, adjust_hue)
    params = (b, c, s, h)
    expected = []
    for i in range(24):
        image = x[i : i + 1]
        for op in perms[i].tolist():
            image = ops[op](image, params[op][i : i + 1])
        expected.append(image)
    torch.testing.assert_close(jitter(x, perms, b, c, s, h), torch.cat(expected), atol=1e-6, rtol=0)
    # the order matters: the first image's parameters in the reverse order give another image
    first = x[:1]
    reverse = jitter(first, perms[-1:], b[:1], c[:1], s[:1], h[:1])
    assert (reverse - expected[0]).abs().max() > 1e-3


def test_color_jitter_draws_orders_then_factors():
    """The documented draws: the orders [N, 4] (argsort of uniforms), then uniforms [4, N] mapped onto
    [max(0, 1 − b), 1 + b], [max(0, 1 − c), 1 + c], [max(0, 1 − s), 1 + s] and [−h, h]."""
    x = images(16, seed=18)
    g = gen(19)
    order = torch.rand(16, 4, generator=g).argsort(dim=1)
    u = torch.rand(4, 16, generator=g)
    b, c, s, h = 0.8 + 0.4 * u[0], 0.6 + 0.8 * u[1], 0.55 + 0.9 * u[2], 0.135 * (2 * u[3] - 1)
    expected = jitter(x, order, b, c, s, h)
    torch.testing.assert_close(color_jitter(x, 0.2, 0.4, 0.45, 0.135, gen(19)), expected, atol=1e-6, rtol=0)
    assert len({tuple(row) for row in order.tolist()}) > 4  # the orders vary from image to image


def test_color_jitter_draws_per_image_factors_in_range():
    x = images(64, seed=6).mul_(0.45).add_(0.05)  # in [0.05, 0.5]: brightness ≤ 1.2 clamps nothing
    out = color_jitter(x, 0.2, 0.0, 0.0, 0.0, gen(7))
    ratio = (out / x).flatten(1)
    per_image = ratio.median(dim=1).values
    assert (per_image >= 0.8 - 1e-5).all() and (per_image <= 1.2 + 1e-5).all()
    torch.testing.assert_close(ratio, per_image[:, None].expand_as(ratio), atol=1e-4, rtol=0)  # one per image
    assert per_image.std() > 0.05
    # hue only: max and max − min of every pixel stay
    x = images(16, seed=8)
    out = color_jitter(x, 0.0, 0.0, 0.0, 0.135, gen(9))
    torch.testing.assert_close(out.amax(1), x.amax(1), atol=1e-5, rtol=0)
    torch.testing.assert_close(out.amax(1) - out.amin(1), x.amax(1) - x.amin(1), atol=1e-5, rtol=0)
    assert (out - x).abs().max() > 0.05
    with pytest.raises(ValueError):
        color_jitter(x, 0.0, 0.0, 0.0, 0.6)


# --- blur -------------------------------------------------------------------------------------------------------


def test_blur_equals_the_2d_gaussian_with_reflect_padding():
    x = images(4, seed=10)
    sigmas = torch.tensor([0.1, 0.3, 0.55, 0.8])
    taps = torch.arange(-3, 4, dtype=torch.float32)
    out = []
    for i, sigma in enumerate(sigmas.tolist()):
        k = torch.exp(-(taps**2) / (2 * sigma**2))
        k2 = torch.outer(k, k) / k.sum() ** 2
        padded = F.pad(x[i : i + 1], (3, 3, 3, 3), mode="reflect")
        out.append(F.conv2d(padded, k2.expand(3, 1, 7, 7), groups=3))
    torch.testing.assert_close(blur(x, 7, sigmas), torch.cat(out), atol=1e-6, rtol=0)
    assert (blur(x, 7, sigmas)[3] - x[3]).abs().max() > 0.1


def test_blur_tiny_sigma_is_about_the_identity_and_a_constant_stays():
    x = images(3, seed=11)
    torch.testing.assert_close(blur(x, 7, torch.full((3,), 0.1)), x, atol=1e-6, rtol=0)
    constant = torch.full((2, 3, 50, 50), 0.37)
    out = gaussian_blur(constant, 7, (0.1, 0.8), gen(12))
    torch.testing.assert_close(out, constant, atol=1e-6, rtol=0)
    # the mean of an image is nearly kept (reflect padding only moves mass near the border)
    sharp = gaussian_blur(x, 7, (0.8, 0.8), gen(12))
    torch.testing.assert_close(sharp.mean(dim=(2, 3)), x.mean(dim=(2, 3)), atol=2e-3, rtol=0)
    with pytest.raises(ValueError):
        blur(x, 4, torch.ones(3))


# --- the random draws -------------------------------------------------------------------------------------------


def test_seeded_generator_repeats_and_another_seed_differs():
    x = images(8, seed=13)
    for op in (
        lambda g: random_rotation(x, 25.0, g),
        lambda g: color_jitter(x, 0.2, 0.4, 0.45, 0.135, g),
        lambda g: gaussian_blur(x, 7, (0.1, 0.8), g),
    ):
        assert torch.equal(op(gen(1)), op(gen(1)))
        assert not torch.equal(op(gen(1)), op(gen(2)))


# --- FaceTransform50 --------------------------------------------------------------------------------------------


def batch(b: int = 2, t: int = 3, seed: int = 14) -> tuple[torch.Tensor, torch.Tensor]:
    g = gen(seed)
    faces = torch.randint(0, 256, (b, t, 50, 50, 3), dtype=torch.uint8, generator=g)
    poses = torch.rand(b, t, 18, 3, generator=g) * 1.6 - 0.8
    poses[..., 2] = 0.9
    return faces, poses


def normalised(faces: torch.Tensor) -> torch.Tensor:
    mean, std = torch.tensor(FACE_MEAN).view(3, 1, 1), torch.tensor(FACE_STD).view(3, 1, 1)
    return (faces.permute(0, 1, 4, 2, 3).float() / 255.0 - mean) / std


def test_face_transform_eval_normalises_only():
    faces, poses = batch()
    module = FaceTransform50().eval()
    assert module.image_size == 50
    out_faces, out_poses = module(faces, poses)
    assert out_faces is not None
    assert out_faces.shape == (2, 3, 3, 50, 50) and out_faces.dtype == torch.float32
    torch.testing.assert_close(out_faces, normalised(faces))
    assert out_poses.shape == (2, 3, 1, 18, 3) and torch.equal(out_poses[:, :, 0], poses)
    again_faces, _ = module(faces, poses)
    assert torch.equal(again_faces, out_faces)


def test_face_transform_train_augments_faces_then_shifts_poses():
    faces, poses = batch()
    module = FaceTransform50().train()
    torch.manual_seed(21)
    out_faces, out_poses = module(faces, poses)
    assert out_faces is not None and out_faces.shape == (2, 3, 3, 50, 50) and out_faces.dtype == torch.float32
    assert out_poses.shape == (2, 3, 1, 18, 3)
    eval_faces = normalised(faces)
    assert all((out_faces[b, t] - eval_faces[b, t]).abs().mean() > 0.05 for b in range(2) for t in range(3))
    assert not torch.equal(out_poses[:, :, 0], poses)
    # the draws: faces from the global generator first, then the pose shift
    g = gen(21)
    torch.testing.assert_close(out_faces, transform_faces50(faces, True, generator=g))
    assert torch.equal(out_poses[:, :, 0], shift_poses(poses, generator=g))
    torch.manual_seed(21)
    repeat_faces, repeat_poses = module(faces, poses)
    assert out_faces is not None and repeat_faces is not None
    assert torch.equal(repeat_faces, out_faces) and torch.equal(repeat_poses, out_poses)


def test_transform_faces50_equals_the_ops_one_after_another():
    faces, _ = batch(seed=15)
    out = transform_faces50(faces, True, generator=gen(22))
    g = gen(22)
    x = faces.reshape(6, 50, 50, 3).permute(0, 3, 1, 2).contiguous()
    x = random_rotation(x, 25.0, g).float() / 255.0
    x = gaussian_blur(color_jitter(x, 0.2, 0.4, 0.45, 0.135, g), 7, (0.1, 0.8), g)
    mean, std = torch.tensor(FACE_MEAN).view(1, 3, 1, 1), torch.tensor(FACE_STD).view(1, 3, 1, 1)
    torch.testing.assert_close(out, ((x - mean) / std).reshape(2, 3, 3, 50, 50), atol=1e-5, rtol=0)


def test_face_transform_with_every_op_off_is_the_eval_transform():
    faces, poses = batch(seed=16)
    module = FaceTransform50(
        pose_shift=False, rotation=0, brightness=0, contrast=0, saturation=0, hue=0, blur_kernel=1
    ).train()
    out_faces, out_poses = module(faces, poses)
    assert out_faces is not None
    assert torch.equal(out_faces, FaceTransform50().eval()(faces, poses)[0])
    assert torch.equal(out_poses[:, :, 0], poses)


def test_face_transform_without_faces():
    faces, poses = batch(seed=17)
    out_faces, out_poses = FaceTransform50(faces=False).train()(faces, poses)
    assert out_faces is None and out_poses.shape == (2, 3, 1, 18, 3)
    out_faces, out_poses = FaceTransform50().eval()(None, poses)
    assert out_faces is None and torch.equal(out_poses[:, :, 0], poses)
