"""A network composed of parts (method §14): the follow-up models IAE and XAE and XAE's ablations.

    faces [B, T, 3, 50, 50] ─ face encoder ─ [B, T, F] ─┐
                                                        ├─ merge ─ [B, T, M] ─ temporal ─ [B, D] ─ classifier ─ [B, C]
    poses [B, T, 1, 18, 3]  ─ pose encoder ─ [B, T, P] ─┘

Each part is one class in `addressee/models/blocks/` and one YAML file under `conf/model/<part>/`; a
model preset (`conf/model/<name>.yaml`) picks one of each and sets their sizes. Hydra instantiates the
two encoders whole and the merge, temporal part and classifier as partials, which `ComposedNet` calls
with the sizes of the part before, so that no size is written twice.

`ComposedNet` has the attributes the rest of the project reads from a network (`face_encoder`,
`pose_encoder`, `fusion` — the merge and the temporal part —, `head`, `classes`, `title`, `run`), so the
streaming split, export, explanations, serving and the MLflow model take it as they take the 2023 one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, cast

import torch
from torch import nn

from addressee.errors import AddresseeError, first_line
from addressee.labels import Labeling, class_names
from addressee.models.network import HEADS, AddresseeNet, Fusion

if TYPE_CHECKING:
    from omegaconf import DictConfig

    from addressee.models.loading import TrainedRun

#: The `model.name` of the 2023 network, which conf/fusion and conf/head build (models/network.py).
PAPER_MODEL = "paper2023"
#: The parts of a composed model, in the order data flows through them (conf/model/<part>/).
PARTS = ("face", "pose", "merge", "temporal", "classifier")


class MergeThenTemporal(Fusion):
    """The fusion of a composed network: per-frame merge, then the temporal part. Called like the 2023
    fusions, `fusion(face [B, T, F], pose [B, T, P]) → [B, D]`."""

    uses = ("face", "pose")

    def __init__(self, merge: nn.Module, temporal: nn.Module):
        super().__init__()
        self.merge: Any = merge  # a merge of blocks/merges.py (forward_with_weights, out_features)
        self.temporal: Any = temporal  # a temporal part of blocks/temporal.py
        self.out_features = int(temporal.out_features)  # type: ignore[arg-type]  # an int attribute of the part

    def forward(self, face: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        return self.temporal(self.merge(face, pose))

    def forward_with_weights(
        self, face: torch.Tensor, pose: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
        """→ (features [B, D], modality weights [B, T, 2] or None, frame weights [B, T] or None)."""
        merged, modality = self.merge.forward_with_weights(face, pose)
        out, frames = self.temporal.forward_with_weights(merged)
        return out, modality, frames


class ComposedNet(AddresseeNet):
    """Face encoder, pose encoder, merge, temporal part, classifier (see the module docstring).

    An `AddresseeNet` by interface — what serving, export and explanations read is here too — but built
    from parts: it does not run `AddresseeNet.__init__`, which builds the 2023 network.

    `merge`, `temporal` and `classifier` are factories (Hydra partials): `merge(face_features,
    pose_features)`, `temporal(in_features)`, `classifier(in_features, n_classes)`. `transform` makes the
    model's input transform (store tensors → network inputs; `eval_transform`)."""

    def __init__(
        self,
        name: str,
        head: str,
        face_encoder: nn.Module,
        pose_encoder: nn.Module,
        merge: Callable[..., nn.Module],
        temporal: Callable[..., nn.Module],
        classifier: Callable[..., nn.Module],
        transform: Callable[..., nn.Module],
    ):
        nn.Module.__init__(self)  # not AddresseeNet.__init__: the parts are given
        if head not in HEADS:
            raise ValueError(f"unknown head {head!r}; expected one of {sorted(HEADS)}")
        self.fusion_name, self.head_name = name, head
        self.classes: tuple[str, ...] = class_names(cast(Labeling, head))
        self.run: TrainedRun | None = None
        # the parts are any encoders and classifier of blocks/ (AddresseeNet types its own, the 2023 ones)
        self.face_encoder, self.pose_encoder = face_encoder, pose_encoder  # type: ignore[assignment]
        merged = merge(face_encoder.out_features, pose_encoder.out_features)
        self.fusion = MergeThenTemporal(merged, temporal(merged.out_features))
        self.head = classifier(self.fusion.out_features, HEADS[head])  # type: ignore[assignment]
        self._transform = transform

    @property
    def title(self) -> str:
        return f"{self.fusion_name} model, {self.head_name} head"

    def eval_transform(self) -> nn.Module:
        """The input transform in evaluation mode (no augmentation)."""
        return self._transform(faces=True).eval()

    def embed(self, faces: torch.Tensor, poses: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-frame embeddings: [B, T, F] and [B, T, P]."""
        face_encoder, pose_encoder = cast(nn.Module, self.face_encoder), cast(nn.Module, self.pose_encoder)
        return self._per_frame(face_encoder, faces), self._per_frame(pose_encoder, poses)

    def forward(self, faces: torch.Tensor | None, poses: torch.Tensor | None) -> torch.Tensor:
        """faces [B, T, 3, 50, 50] (normalised), poses [B, T, 1, 18, 3] → log-probabilities [B, C]. Both
        modalities are needed: every composed model uses the face and the pose."""
        if faces is None or poses is None:
            raise ValueError(f"the {self.fusion_name} model uses the face and the pose: neither may be None")
        face, pose = self.embed(faces, poses)
        return self.head(self.fusion(face, pose))

    def explain(self, faces: torch.Tensor, poses: torch.Tensor) -> dict[str, Any]:
        """The forward pass with the model's own explanations: `log_probs` [B, C]; `modality` [B, T, 2]
        (face, pose weights per frame) or None; `frames` α [B, T] or None; `face_attention` [B, T, 144] —
        the ViT's class-token attention over the patches, last block, mean over heads — or None."""
        b, t = faces.shape[:2]
        face_attention = None
        with_attention = getattr(self.face_encoder, "forward_with_attention", None)
        if with_attention is not None:
            flat, attention = with_attention(faces.flatten(0, 1))
            face = flat.view(b, t, -1)
            face_attention = attention[:, -1].mean(dim=1).view(b, t, -1)
        else:
            face = self._per_frame(cast(nn.Module, self.face_encoder), faces)
        pose = self._per_frame(cast(nn.Module, self.pose_encoder), poses)
        features, modality, frames = cast(MergeThenTemporal, self.fusion).forward_with_weights(face, pose)
        return {
            "log_probs": self.head(features),
            "modality": modality,
            "frames": frames,
            "face_attention": face_attention,
        }


def build_composed(model: DictConfig, head: str, transform: DictConfig) -> ComposedNet:
    """conf/model (its five parts) + the head's labelling + conf/input → the untrained network."""
    from hydra.utils import instantiate

    missing = [part for part in PARTS if part not in model]
    if missing:
        raise AddresseeError("model", f"{model.get('name')!r} lacks its {', '.join(missing)} part(s)")
    built: dict[str, Any] = {}
    for part in PARTS:  # each part's own error, named by its key: "model.face.embed_dim: must be …"
        check_arguments(part, model[part])
        try:
            built[part] = instantiate(model[part], _partial_=part not in ("face", "pose"))
        except Exception as err:  # Hydra wraps the class's own TypeError / ValueError
            raise AddresseeError(f"model.{part}", _cause(err)) from None
    net = None
    try:
        net = ComposedNet(
            str(model.name),
            head,
            built["face"],
            built["pose"],
            built["merge"],
            built["temporal"],
            built["classifier"],
            instantiate(transform, _partial_=True),
        )
    except (ValueError, TypeError) as err:  # sizes that do not fit together (merge of unequal embeddings)
        raise AddresseeError("model", first_line(err)) from None
    return net


#: The arguments a part's class is given by `ComposedNet`, not by its YAML.
WIRED = {"face_features", "pose_features", "in_features", "n_classes"}


def check_arguments(part: str, block: DictConfig) -> None:
    """A part's YAML against its class's constructor: every key one of its arguments, every whole-number
    argument (sizes, depths, heads) a whole number ≥ 1 — refused in one line naming `model.<part>.<key>`."""
    import inspect

    from hydra.utils import get_class

    try:
        cls = get_class(str(block._target_))
    except Exception:  # Hydra's own error for a class path that does not import
        raise AddresseeError(f"model.{part}._target_", f"{block._target_!r} is not an importable class") from None
    parameters = inspect.signature(cls).parameters  # the constructor's, without self
    known = [name for name in parameters if name not in WIRED]
    for item, value in block.items():
        key = str(item)
        if key == "_target_":
            continue
        if key not in parameters or key in WIRED:
            raise AddresseeError(
                f"model.{part}.{key}", f"is not an argument of {cls.__name__}; expected one of {', '.join(known)}"
            )
        annotation = str(parameters[key].annotation)
        whole = annotation.startswith("int") and value is not None
        if whole and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise AddresseeError(f"model.{part}.{key}", f"must be a whole number ≥ 1, not {value!r}")


def _cause(err: BaseException) -> str:
    """The innermost message of a Hydra instantiation error, on one line."""
    while err.__cause__ is not None:
        err = err.__cause__
    return first_line(err)


def is_composed(cfg: DictConfig) -> bool:
    """Whether a run config describes a composed model (conf/model/<name>.yaml with parts), not the 2023 one."""
    from omegaconf import OmegaConf

    return OmegaConf.select(cfg, "model.name", default=PAPER_MODEL) != PAPER_MODEL


def model_name(cfg: DictConfig) -> str:
    """What a run config trains, in a word: the composed model's name, or the 2023 model's fusion."""
    return str(cfg.model.name) if is_composed(cfg) else str(cfg.fusion.name)


def describe_model(cfg: DictConfig) -> str:
    """e.g. "xae model, three_class head" or "intermediate fusion, three_class head"."""
    kind = "model" if is_composed(cfg) else "fusion"
    return f"{model_name(cfg)} {kind}, {cfg.head.name} head"
