"""The network, top to bottom (method §6): two per-frame encoders, a fusion strategy, a head.

    faces [B, T, 3, 160, 160] ─ FaceEncoder ─ [B, T, 578] ─┐
                                                            ├─ fusion ─ [B, 128] ─ Head ─ log-probs [B, C]
    poses [B, T, 1, 18, 3]  ─ PoseEncoder ─ [B, T, 20]  ─┘

The four strategies of the paper are `FUSIONS` entries; a fifth (attention, a transformer) is one more
class here and one more file in conf/fusion/. Parameter counts match method §6 exactly (a test asserts).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, ClassVar, cast

import torch
from torch import nn

from addressee.labels import CLASSES, Labeling, class_names

if TYPE_CHECKING:
    from addressee.models.loading import TrainedRun

# ------------------------------------------------------------------------------------------- encoders


#: The smallest face size the convolutions and pools leave a feature map for: ((S − 10) // 2 − 6) // 2 ≥ 1.
MIN_IMAGE_SIZE = 26


class FaceEncoder(nn.Module):
    """[N, 3, S, S] → [N, 578]. No activation after the first conv of each block (method §6)."""

    def __init__(self, image_size: int = 160, hidden: int = 4624, embedding: int = 578):
        super().__init__()
        if image_size < MIN_IMAGE_SIZE:
            raise ValueError(f"image_size {image_size} is below the face CNN's minimum of {MIN_IMAGE_SIZE} pixels")
        self.features = nn.Sequential(
            nn.Conv2d(3, 6, 7),
            nn.Conv2d(6, 8, 5),
            nn.LeakyReLU(),
            nn.MaxPool2d(2),
            nn.Conv2d(8, 12, 5),
            nn.Conv2d(12, 16, 3),
            nn.LeakyReLU(),
            nn.MaxPool2d(2),
            nn.Flatten(),
        )
        with torch.no_grad():  # flatten size from the input size (16·34·34 = 18,496 at 160)
            flat = self.features(torch.zeros(1, 3, image_size, image_size)).shape[1]
        self.project = nn.Sequential(nn.Linear(flat, hidden), nn.LeakyReLU(), nn.Linear(hidden, embedding))
        self.image_size, self.out_features = image_size, embedding
        self.channels_last = False

    def use_channels_last(self) -> FaceEncoder:
        """Convolutions in channels-last memory format (NHWC): oneDNN's fast layout on CPUs, no reorders
        around every convolution and pooling. Same parameters, same state dict."""
        self.features.to(memory_format=torch.channels_last)  # type: ignore[call-overload]  # torch's stubs lack it
        self.channels_last = True
        return self

    def forward(self, faces: torch.Tensor) -> torch.Tensor:
        if self.channels_last:
            faces = faces.contiguous(memory_format=torch.channels_last)
        return self.project(self.features(faces))


class PoseEncoder(nn.Module):
    """[N, 1, 18, 3] → [N, 20]: convolutions along the keypoint axis."""

    def __init__(self, embedding: int = 20):
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv2d(1, 16, (3, 1)),
            nn.Conv2d(16, 16, (3, 1)),
            nn.LeakyReLU(),
            nn.MaxPool2d((2, 1)),
            nn.Conv2d(16, 32, (3, 1)),
            nn.Conv2d(32, 32, (3, 1)),
            nn.LeakyReLU(),
            nn.MaxPool2d(2),
            nn.Flatten(),
        )
        flat = self.features(torch.zeros(1, 1, 18, 3)).shape[1]
        self.project = nn.Sequential(nn.Linear(flat, 24), nn.LeakyReLU(), nn.Linear(24, embedding))
        self.out_features = embedding

    def forward(self, poses: torch.Tensor) -> torch.Tensor:
        return self.project(self.features(poses))


# ------------------------------------------------------------------------------------ temporal, fusion


class Temporal(nn.Module):
    """LSTM over the T frames, output of the last step, then Linear(hidden → out)."""

    def __init__(self, in_features: int, hidden: int, out: int = 128):
        super().__init__()
        self.lstm = nn.LSTM(in_features, hidden, num_layers=1, batch_first=True)
        self.project = nn.Linear(hidden, out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # [B, T, F] → [B, out]
        output, _ = self.lstm(x)
        return self.project(output[:, -1])


class Fusion(nn.Module):
    """What every fusion strategy is: it `uses` some of the modalities ("face", "pose"), takes the per-frame
    embeddings of both (None for one it does not use) and gives `out_features` features per sequence."""

    uses: ClassVar[tuple[str, ...]]
    out_features: int


class IntermediateFusion(Fusion):
    """Exp. 1.a: per frame, face embedding ⊕ pose embedding repeated `pose_repeat` times (578 + 29·20
    = 1,158), one LSTM over both. The repetition gives the 20-d pose as much room as the 578-d face."""

    uses = ("face", "pose")

    def __init__(
        self, face_features: int, pose_features: int, pose_repeat: int = 29, hidden: int = 512, out: int = 128
    ):
        super().__init__()
        self.pose_repeat, self.out_features = pose_repeat, out
        self.temporal = Temporal(face_features + pose_repeat * pose_features, hidden, out)

    def forward(self, face: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        return self.temporal(torch.cat([face, pose.repeat(1, 1, self.pose_repeat)], dim=-1))


class LateFusion(Fusion):
    """Exp. 1.b: one LSTM per modality, their outputs concatenated and merged by Linear(256 → 128)."""

    uses = ("face", "pose")

    def __init__(
        self, face_features: int, pose_features: int, face_hidden: int = 512, pose_hidden: int = 256, out: int = 128
    ):
        super().__init__()
        self.out_features = out
        self.face = Temporal(face_features, face_hidden, out)
        self.pose = Temporal(pose_features, pose_hidden, out)
        self.merge = nn.Linear(2 * out, out)

    def forward(self, face: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        return self.merge(torch.cat([self.face(face), self.pose(pose)], dim=-1))


class FaceOnly(Fusion):
    """Exp. 1.c: LSTM(578 → 512) over the face embeddings."""

    uses = ("face",)

    def __init__(self, face_features: int, pose_features: int | None = None, hidden: int = 512, out: int = 128):
        super().__init__()
        self.out_features = out
        self.temporal = Temporal(face_features, hidden, out)

    def forward(self, face: torch.Tensor, pose: None = None) -> torch.Tensor:
        return self.temporal(face)


class PoseOnly(Fusion):
    """Exp. 1.d: LSTM(20 → 256) over the pose embeddings (256 as the paper's Table I, method §12)."""

    uses = ("pose",)

    def __init__(self, face_features: int | None, pose_features: int, hidden: int = 256, out: int = 128):
        super().__init__()
        self.out_features = out
        self.temporal = Temporal(pose_features, hidden, out)

    def forward(self, face: None, pose: torch.Tensor) -> torch.Tensor:
        return self.temporal(pose)


FUSIONS: dict[str, type[Fusion]] = {
    "intermediate": IntermediateFusion,
    "late": LateFusion,
    "face": FaceOnly,
    "pose": PoseOnly,
}
HEADS: dict[str, int] = {head: len(classes) for head, classes in CLASSES.items()}  # classes per head


# ----------------------------------------------------------------------------------------- the network


class AddresseeNet(nn.Module):
    """Encoders (only those the fusion uses) → fusion → LeakyReLU · Linear(128 → C) · LogSoftmax."""

    def __init__(self, fusion: str, head: str, image_size: int = 160, fusion_kwargs: dict | None = None):
        super().__init__()
        if fusion not in FUSIONS:
            raise ValueError(f"unknown fusion {fusion!r}; expected one of {sorted(FUSIONS)}")
        if head not in HEADS:
            raise ValueError(f"unknown head {head!r}; expected one of {sorted(HEADS)}")
        strategy = FUSIONS[fusion]
        self.fusion_name, self.head_name = fusion, head
        self.run: TrainedRun | None = None  # set by from_run: where the trained weights came from
        self.classes: tuple[str, ...] = class_names(cast(Labeling, head))  # a HEADS key: checked above
        self.face_encoder = FaceEncoder(image_size) if "face" in strategy.uses else None
        self.pose_encoder = PoseEncoder() if "pose" in strategy.uses else None
        face_features = self.face_encoder.out_features if self.face_encoder else None
        pose_features = self.pose_encoder.out_features if self.pose_encoder else None
        self.fusion = strategy(face_features, pose_features, **(fusion_kwargs or {}))
        self.head = nn.Sequential(
            nn.LeakyReLU(), nn.Linear(self.fusion.out_features, HEADS[head]), nn.LogSoftmax(dim=-1)
        )

    @classmethod
    def from_run(cls, source: str | Path, tracking_uri: str | None = None) -> AddresseeNet:
        """The trained network of a run folder, `runs:/<run_id>` or `models:/<name>/<version>`, in
        evaluation mode; `net.run` holds its source, folder and config (models/loading.py)."""
        from addressee.models.loading import from_run

        return from_run(source, tracking_uri)

    @property
    def title(self) -> str:
        return f"{self.fusion_name} fusion, {self.head_name} head"

    @staticmethod
    def _per_frame(encoder: nn.Module, x: torch.Tensor | None) -> torch.Tensor:
        assert x is not None, "the fusion uses this modality: its input may not be None"
        b, t = x.shape[:2]
        return encoder(x.flatten(0, 1)).view(b, t, -1)

    def forward(self, faces: torch.Tensor | None, poses: torch.Tensor | None) -> torch.Tensor:
        """faces [B, T, 3, 160, 160] (normalised), poses [B, T, 1, 18, 3] → log-probabilities [B, C].
        A modality the fusion does not use may be None."""
        face = self._per_frame(self.face_encoder, faces) if self.face_encoder is not None else None
        pose = self._per_frame(self.pose_encoder, poses) if self.pose_encoder is not None else None
        return self.head(self.fusion(face, pose))


def build_model(fusion: str, head: str, **overrides) -> AddresseeNet:
    """method §10: the plain network. `overrides` go to the fusion (e.g. `pose_repeat=1`, `hidden=256`),
    except `image_size`, which sizes the face encoder."""
    image_size = overrides.pop("image_size", 160)
    return AddresseeNet(fusion, head, image_size=image_size, fusion_kwargs=overrides)


def count_parameters(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters() if p.requires_grad)
