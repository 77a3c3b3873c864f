"""The follow-up models' face augmentation, batched in torch: torchvision's rotation, colour jitter and
Gaussian blur as batched tensor ops (their 50×50 input transform, which draws them: transform50.py).

Those models train on the stored 50×50 RGB crops with torchvision's RandomRotation(25) → ColorJitter(0.2, 0.4,
0.45, 0.135) → GaussianBlur(7, (0.1, 0.8)) applied to each frame's image with its own random draws, then
Normalize with the corpus statistics; evaluation only normalises. Here every op works on a whole batch of float
images [N, 3, H, W] in [0, 1] at once, drawing per-image parameters from an optional `torch.Generator`, on
whatever device the batch is on.

Where this differs from torchvision's PIL path (same distributions of the random parameters, same geometry):

- float images throughout: the PIL path goes back to uint8 after every op (rotation excepted, which only moves
  pixels): its blends (brightness, contrast, saturation) truncate, about −½ level each, its blur rounds;
- contrast blends with the float mean of the grayscale image and saturation with the float grayscale image
  (ITU-R 601-2 weights 0.299, 0.587, 0.114, as PIL's `convert("L")`); PIL rounds both to uint8 first;
- hue is shifted in float HSV; PIL converts to 8-bit HSV (hue in 1/256 turns) and adds the shift as a whole
  number of 1/255 turns (hue · 255 truncated), wrapping in uint8;
- rotation computes its source coordinates in float32 where PIL uses double: a source coordinate within
  ~1e-6 pixel of a pixel border may land in the neighbouring pixel (0.03 % of the pixels over [−25°, 25°]);
- the random numbers come from batched draws (a different stream from torchvision's per-call draws).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

#: ITU-R 601-2 luma, the weights of PIL's convert("L").
GRAY_WEIGHTS = (0.299, 0.587, 0.114)
#: The colour-jitter ops by index in an order [N, 4].
BRIGHTNESS, CONTRAST, SATURATION, HUE = 0, 1, 2, 3


def _uniform(n: int, low: float, high: float, device: torch.device, generator: torch.Generator | None) -> torch.Tensor:
    """[n] float32 uniform in [low, high] on `device`."""
    return low + (high - low) * torch.rand(n, device=device, generator=generator)


# --- rotation ---------------------------------------------------------------------------------------------------


def rotate(images: torch.Tensor, angles: torch.Tensor) -> torch.Tensor:
    """Rotate images [N, C, H, W] by angles [N] (degrees, positive = counter-clockwise) about the image centre
    (W/2, H/2) in pixel-edge coordinates, as PIL's `Image.rotate(angle, resample=NEAREST)`: each output pixel
    centre is mapped back into the source and takes the pixel it falls in (floor of the source coordinate);
    outside the source it gets 0. Returns [N, C, H, W] in `images`' dtype (any dtype: pixels are only moved).

    One gather from the source padded with a ring of zeros; source coordinates are clamped into that ring."""
    n, c, h, w = images.shape
    theta = angles.to(device=images.device, dtype=torch.float32) * (math.pi / 180.0)
    cos, sin = theta.cos()[:, None, None], theta.sin()[:, None, None]  # [N, 1, 1]
    xs = (torch.arange(w, device=images.device, dtype=torch.float32) + (0.5 - w / 2.0))[None, None, :]
    ys = (torch.arange(h, device=images.device, dtype=torch.float32) + (0.5 - h / 2.0))[None, :, None]
    x_in = (cos * xs - sin * ys + w / 2.0).floor_().clamp_(-1.0, float(w))  # [N, H, W]
    y_in = (sin * xs + cos * ys + h / 2.0).floor_().clamp_(-1.0, float(h))
    index = y_in.add_(1.0).mul_(w + 2).add_(x_in).add_(1.0).long()  # into the padded image, flattened
    padded = F.pad(images, (1, 1, 1, 1)).reshape(n, c, (h + 2) * (w + 2))
    return padded.gather(2, index.view(n, 1, h * w).expand(n, c, h * w)).view(n, c, h, w)


def random_rotation(images: torch.Tensor, degrees: float, generator: torch.Generator | None = None) -> torch.Tensor:
    """torchvision's RandomRotation(degrees) (nearest, expand=False, centre, fill 0) on images [N, C, H, W]:
    one angle per image, uniform in [−degrees, degrees]. `degrees=0` returns the images unchanged."""
    if degrees < 0:
        raise ValueError(f"degrees must be ≥ 0, got {degrees}")
    if degrees == 0:
        return images
    return rotate(images, _uniform(images.shape[0], -degrees, degrees, images.device, generator))


# --- colour jitter ----------------------------------------------------------------------------------------------


def _gray_weights(like: torch.Tensor) -> torch.Tensor:
    return torch.tensor(GRAY_WEIGHTS, device=like.device, dtype=like.dtype)


def grayscale(images: torch.Tensor) -> torch.Tensor:
    """Luma of RGB images [N, 3, H, W] → [N, 1, H, W] (weights `GRAY_WEIGHTS`)."""
    n, _, h, w = images.shape
    return (_gray_weights(images) @ images.reshape(n, 3, h * w)).view(n, 1, h, w)


def _blend(images: torch.Tensor, degenerate: torch.Tensor, factors: torch.Tensor) -> torch.Tensor:
    """torchvision's `_blend`: factor · image + (1 − factor) · degenerate, clamped to [0, 1]; factors [N]."""
    return torch.lerp(degenerate.expand_as(images), images, factors.view(-1, 1, 1, 1)).clamp_(0.0, 1.0)


def adjust_brightness(images: torch.Tensor, factors: torch.Tensor) -> torch.Tensor:
    """images [N, 3, H, W] in [0, 1] blended with black by factors [N] (1 = unchanged), clamped."""
    return _blend(images, torch.zeros_like(images[:, :1]), factors)


def adjust_contrast(images: torch.Tensor, factors: torch.Tensor) -> torch.Tensor:
    """images [N, 3, H, W] blended with the mean of their grayscale image by factors [N], clamped."""
    return _blend(images, grayscale(images).mean(dim=(2, 3), keepdim=True), factors)


def adjust_saturation(images: torch.Tensor, factors: torch.Tensor) -> torch.Tensor:
    """images [N, 3, H, W] blended with their grayscale image by factors [N] (0 = gray), clamped."""
    return _blend(images, grayscale(images), factors)


def rgb_to_hsv(images: torch.Tensor) -> torch.Tensor:
    """RGB [N, 3, H, W] in [0, 1] → HSV [N, 3, H, W], every channel in [0, 1] (hue in turns, 0 = red; hue and
    saturation 0 where the pixel is gray, saturation 0 where it is black)."""
    r, g, b = images.unbind(1)
    value = images.amax(dim=1)
    delta = value - images.amin(dim=1)
    saturation = delta / torch.where(value > 0, value, torch.ones_like(value))
    safe = torch.where(delta > 0, delta, torch.ones_like(delta))
    sector = torch.where(
        value == r, (g - b) / safe, torch.where(value == g, (b - r) / safe + 2.0, (r - g) / safe + 4.0)
    )  # in [−1, 5]: hue in sixths of a turn
    hue = torch.remainder(sector / 6.0, 1.0)
    return torch.stack((hue, saturation, value), dim=1)


def hsv_to_rgb(images: torch.Tensor) -> torch.Tensor:
    """HSV [N, 3, H, W] (hue in turns, any real value; saturation and value in [0, 1]) → RGB [N, 3, H, W]:
    channel n ∈ (R, G, B) is v − v·s·clamp(min(k, 4 − k), 0, 1) with k = (m + 6·hue) mod 6, m = 5, 3, 1."""
    hue, saturation, value = images[:, 0:1], images[:, 1:2], images[:, 2:3]
    m = torch.tensor((5.0, 3.0, 1.0), device=images.device, dtype=images.dtype).view(1, 3, 1, 1)
    k = torch.remainder(m + 6.0 * hue, 6.0)
    ramp = torch.minimum(k, 4.0 - k).clamp_(0.0, 1.0)
    return value - value * saturation * ramp


def _shift_hue(flat: torch.Tensor, shifts: torch.Tensor) -> torch.Tensor:
    """`adjust_hue` on flattened images [N, 3, P], with in-place steps (a CPU spends its time here on memory).
    The HSV round trip without saturation or value: with V = max, D = max − min and the hue h in sixths (from
    the one-hot of the first maximal channel, R before G before B), channel n comes back as
    V − D·clamp(min(k, 4 − k), 0, 1), k = (m_n + h + 6·shift) mod 6, (m_R, m_G, m_B) = (5, 3, 1)."""
    r, g, b = flat.unbind(1)
    value = flat.amax(dim=1)
    delta = flat.amin(dim=1).neg_().add_(value)
    is_r = value.eq(r).to(flat.dtype)
    is_g = value.eq(g).to(flat.dtype).sub_(is_r).clamp_(min=0.0)
    is_b = is_r.add(is_g).neg_().add_(1.0)
    # h·D: (g − b) where R is maximal, (b − r) + 2D where G is, (r − g) + 4D where B is; h in [−1, 5]
    sector = torch.sub(g, b).mul_(is_r)
    term = torch.sub(b, r).add_(delta, alpha=2.0).mul_(is_g)
    sector.add_(term)
    torch.sub(r, g, out=term).add_(delta, alpha=4.0).mul_(is_b)
    sector.add_(term).div_(delta.clamp(min=torch.finfo(flat.dtype).tiny)).add_(6.0 * shifts.view(-1, 1))
    m = torch.tensor((5.0, 3.0, 1.0), device=flat.device, dtype=flat.dtype).view(1, 3, 1)
    k = sector.unsqueeze(1) + m  # [N, 3, P] in [−3, 13]
    wrap = torch.div(k, 6.0).floor_().mul_(6.0)
    k.sub_(wrap)  # mod 6
    torch.mul(k, -1.0, out=wrap).add_(4.0)
    torch.minimum(k, wrap, out=k).clamp_(0.0, 1.0).mul_(delta.unsqueeze(1))
    return torch.sub(value.unsqueeze(1), k, out=k)


def adjust_hue(images: torch.Tensor, shifts: torch.Tensor) -> torch.Tensor:
    """images [N, 3, H, W] in [0, 1] with their HSV hue shifted by shifts [N] turns (in [−0.5, 0.5])."""
    n, _, h, w = images.shape
    return _shift_hue(images.reshape(n, 3, h * w), shifts).view(n, 3, h, w)


def _blend_into(
    flat: torch.Tensor,
    ops: torch.Tensor,
    brightness: torch.Tensor | None,
    contrast: torch.Tensor | None,
    saturation: torch.Tensor | None,
) -> None:
    """One jitter slot's brightness, contrast and saturation images, in place on flat images [M, 3, P]: ops [M]
    names each image's op; the others (factor 1, an exact identity of torch.lerp) stay as they are."""
    factors = torch.ones(flat.shape[0], device=flat.device, dtype=flat.dtype)
    degenerate = torch.zeros((), device=flat.device, dtype=flat.dtype)
    gray = _gray_weights(flat) @ flat if contrast is not None or saturation is not None else None  # [M, P]
    if brightness is not None:
        factors = torch.where(ops == BRIGHTNESS, brightness, factors)
    if contrast is not None:
        chosen = ops == CONTRAST
        factors = torch.where(chosen, contrast, factors)
        assert gray is not None
        degenerate = gray.mean(dim=1, keepdim=True) * chosen.to(flat.dtype)[:, None]  # [M, 1]
    if saturation is not None:
        chosen = ops == SATURATION
        factors = torch.where(chosen, saturation, factors)
        assert gray is not None
        degenerate = torch.addcmul(degenerate, gray, chosen.to(flat.dtype)[:, None])  # [M, P]
    degenerate = degenerate.view(flat.shape[0], 1, -1) if degenerate.dim() else degenerate
    torch.lerp(degenerate.expand_as(flat), flat, factors.view(-1, 1, 1), out=flat).clamp_(0.0, 1.0)


def jitter(
    images: torch.Tensor,
    order: torch.Tensor,
    brightness: torch.Tensor | None = None,
    contrast: torch.Tensor | None = None,
    saturation: torch.Tensor | None = None,
    hue: torch.Tensor | None = None,
) -> torch.Tensor:
    """Colour jitter with given parameters: images [N, 3, H, W] in [0, 1]; order [N, 4] long, a permutation of
    (BRIGHTNESS, CONTRAST, SATURATION, HUE) per image, applied left to right; factors [N] per op (brightness,
    contrast, saturation: 1 = unchanged; hue: a shift in turns; None: the op is skipped). Returns a new tensor.

    Slot by slot over the whole batch: the images are first sorted by the slot of their hue op, so that a slot's
    hue images are one contiguous block (shifted at once) and the rest of the slot is one or two blocks of
    brightness, contrast and saturation images (one blend each); the result is put back in the input order."""
    n, _, h, w = images.shape
    flat = images.reshape(n, 3, h * w)
    linear = brightness is not None or contrast is not None or saturation is not None
    sizes = [0, 0, 0, 0]
    perm = None
    if hue is not None:
        hue_slot = (order == HUE).nonzero()[:, 1]  # [N]: one HUE per row, rows in order
        perm = hue_slot.argsort(stable=True)
        sizes = (hue_slot[:, None] == torch.arange(4, device=hue_slot.device)).sum(dim=0).tolist()
        flat = flat.index_select(0, perm)
        order = order.index_select(0, perm)
        brightness, contrast, saturation, hue = (
            None if f is None else f.index_select(0, perm) for f in (brightness, contrast, saturation, hue)
        )
    else:
        flat = flat.clone()
    start = 0
    for slot in range(4):
        stop = start + sizes[slot]  # the hue block of this slot: [start, stop)
        if linear:
            for low, high in ((0, start), (stop, n)) if stop > start else ((0, n),):
                if high > low:
                    parts = (None if f is None else f[low:high] for f in (brightness, contrast, saturation))
                    _blend_into(flat[low:high], order[low:high, slot], *parts)
        if hue is not None and stop > start:
            flat[start:stop] = _shift_hue(flat[start:stop], hue[start:stop])
        start = stop
    if perm is not None:
        flat = torch.empty_like(flat).index_copy_(0, perm, flat)
    return flat.view(n, 3, h, w)


def color_jitter(
    images: torch.Tensor,
    brightness: float,
    contrast: float,
    saturation: float,
    hue: float,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """torchvision's ColorJitter(brightness, contrast, saturation, hue) on images [N, 3, H, W] in [0, 1], per
    image: factors uniform in [max(0, 1 − b), 1 + b], [max(0, 1 − c), 1 + c], [max(0, 1 − s), 1 + s], a hue
    shift uniform in [−h, h], the four ops in a random order, each clamped to [0, 1]. An argument 0 skips its op;
    all four 0 return the images unchanged. Draws: the orders [N, 4], then the four parameters [4, N]."""
    for name, value in (("brightness", brightness), ("contrast", contrast), ("saturation", saturation)):
        if value < 0:
            raise ValueError(f"{name} must be ≥ 0, got {value}")
    if not 0 <= hue <= 0.5:
        raise ValueError(f"hue must be in [0, 0.5], got {hue}")
    if brightness == contrast == saturation == hue == 0:
        return images
    n = images.shape[0]
    order = torch.rand(n, 4, device=images.device, generator=generator).argsort(dim=1)
    u = torch.rand(4, n, device=images.device, generator=generator).to(images.dtype)

    def factor(value: float, draw: torch.Tensor) -> torch.Tensor | None:
        low = max(0.0, 1.0 - value)
        return low + (1.0 + value - low) * draw if value > 0 else None

    return jitter(
        images,
        order,
        factor(brightness, u[0]),
        factor(contrast, u[1]),
        factor(saturation, u[2]),
        hue * (2.0 * u[3] - 1.0) if hue > 0 else None,
    )


# --- blur -------------------------------------------------------------------------------------------------------


def blur_normalised(
    images: torch.Tensor,
    kernel_size: int,
    sigmas: torch.Tensor,
    scale: torch.Tensor | None = None,
    bias: torch.Tensor | None = None,
) -> torch.Tensor:
    """`blur`, then optionally · scale [C] + bias [C] per channel (folded into the second pass's weights)."""
    if kernel_size < 1 or kernel_size % 2 == 0:
        raise ValueError(f"kernel_size must be odd and positive, got {kernel_size}")
    n, c, h, w = images.shape
    half = kernel_size // 2
    x = torch.linspace(-half, half, kernel_size, device=images.device, dtype=images.dtype)
    kernel = torch.exp(-0.5 * (x[None, :] / sigmas.to(images)[:, None]) ** 2)
    kernel = kernel / kernel.sum(dim=1, keepdim=True)
    # weights below 1e-20 (a small sigma's outer taps) would make the convolution compute in denormals, several
    # times slower on a CPU; zeroed they move a result by less than 1e-20, far below float32's resolution
    kernel = kernel.masked_fill_(kernel < 1e-20, 0.0).repeat_interleave(c, dim=0)  # [N·C, k]
    second = kernel if scale is None else kernel * scale.repeat(n)[:, None]
    padded = F.pad(images.reshape(n * c, h, w), (half, half, half, half), mode="reflect").unsqueeze(0)
    rows = F.conv2d(padded, kernel.view(n * c, 1, 1, kernel_size), groups=n * c)
    out = F.conv2d(rows, second.view(n * c, 1, kernel_size, 1), None if bias is None else bias.repeat(n), groups=n * c)
    return out.view(n, c, h, w)


def blur(images: torch.Tensor, kernel_size: int, sigmas: torch.Tensor) -> torch.Tensor:
    """torchvision's gaussian_blur with a square kernel on images [N, C, H, W], one sigma per image (sigmas
    [N]): weights exp(−x²/2σ²) at x = −k//2 … k//2, normalised; reflect padding; a separable depthwise
    convolution (a row pass, then a column pass). Returns [N, C, H, W]."""
    return blur_normalised(images, kernel_size, sigmas)


def blur_sigmas(
    n: int, sigma_range: tuple[float, float], device: torch.device, generator: torch.Generator | None
) -> torch.Tensor:
    """[n] sigmas uniform in sigma_range."""
    low, high = sigma_range
    if not 0 < low <= high:
        raise ValueError(f"sigma_range must be 0 < min ≤ max, got {sigma_range}")
    return _uniform(n, low, high, device, generator)


def gaussian_blur(
    images: torch.Tensor,
    kernel_size: int,
    sigma_range: tuple[float, float],
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """torchvision's GaussianBlur(kernel_size, sigma_range) on images [N, C, H, W]: one sigma per image,
    uniform in sigma_range. `kernel_size=1` returns the images unchanged."""
    if kernel_size == 1:
        return images
    return blur_normalised(images, kernel_size, blur_sigmas(images.shape[0], sigma_range, images.device, generator))
