"""Every command's config schema (addressee/schemas, docs/configuration.md): every leaf key of every
composed default config is tried with a value of the wrong type and a bad one, and each is refused in one
line naming the key; an unknown key gets the nearest known one; the names the schemas list by hand
(fusions, precisions, Trainer arguments) are held equal to the code they mirror."""

from __future__ import annotations

import copy
import inspect
import subprocess
from typing import get_args

import pytest
from launcher import run_python

from addressee.config import compose
from addressee.errors import AddresseeError
from addressee.paths import PROJECT_DIR
from addressee.schemas import COMMANDS, as_data, check
from addressee.schemas.fields import Check, Variants, leaves
from addressee.schemas.model_parts import FUSIONS, Model, NetworkPart
from addressee.schemas.report import options
from addressee.schemas.trainer import Accelerator, Precision, Trainer

#: The composed configs each command is walked in: its defaults (the `???` keys filled with dummy
#: values), and the other options of every group, so that each variant's keys are tried too.
COMPOSITIONS: dict[str, list[list[str]]] = {
    "train": [
        [],
        [
            "data=store",
            "data.path=/s",
            "fusion=late",
            "callbacks/stopping=lightning",
            "callbacks/checkpoint=best",
            "logger=none",
            "trainer=gpu_ddp",
            "head=binary",
        ],
        ["fusion=face", "optim=reference_late", "experiment=quickstart", "callbacks/stopping=none"],
        ["fusion=pose", "sweep=optuna", "trainer=ddp", "experiment=paper"],
        ["model=xae", "sweep=compare"],
        ["model=gru_only", "experiment=quickstart"],
    ],
    "preprocess": [["corpus.root=/corpus", "output=/store"], ["corpus.root=/c", "output=/s", "corpus.slots=[a,b]"]],
    "estimate": [
        ["run=/run", "video=v.mp4", "out=/out", "speaker=left", "pose.dir=/poses"],
        ["run=/run", "video=0", "out=/out", "utterances=u.csv", "pose.source=mediapipe", "threads=2"],
        ["run=/run", "video=v.mp4", "out=/out", "pose.dir=/p", "labels=l.csv", "speech.direction.microphones=nao"],
        ["run=/run", "video=0", "out=/out", "speaker=alone", "pose.source=mediapipe"],
    ],
    "speakers": [
        ["video=v.avi", "out=o.csv", "pose.dir=/p"],
        [
            "video=v.avi",
            "out=o.csv",
            "pose.source=mediapipe",
            "labels=l.csv",
            "speech.voice.backend=webrtc",
            "speech.direction.microphones=[[0,0.1,0],[0,-0.1,0]]",
            "speech.audio=a.wav",
            "speech.mouth.backend=pixels",
        ],
    ],
    "explain": [["run=/run"], ["run=/run", "fold=1", "data.source=store", "data.path=/s", "max_sequences=3"]],
    "export": [["run=/run", "out=/out"]],
}
#: Distinct leaf keys each command's walk reaches.
KEYS = {"train": 131, "preprocess": 25, "estimate": 46, "explain": 12, "export": 4, "report": 6, "speakers": 37}


def configs(command: str) -> list[dict]:
    if command == "report":  # argparse's: a new option needs its schema field
        from addressee.report.__main__ import parse_args

        return [options(vars(parse_args(["--sweep", "exp1"])))]
    name = "config" if command == "train" else command
    return [as_data(compose(overrides, name)) for overrides in COMPOSITIONS[command]]


@pytest.fixture(scope="module")
def composed() -> dict[str, list[dict]]:
    return {command: configs(command) for command in COMMANDS}


def assign(data: dict, key: str, value) -> dict:
    data = copy.deepcopy(data)
    *parents, last = key.split(".") if not key.startswith("--") else [key]
    node = data
    for part in parents:
        node = node[part]
    if value is DELETE:
        del node[last]
    else:
        node[last] = value
    return data


DELETE = object()


def refused(command: str, data: dict, key: str) -> AddresseeError:
    with pytest.raises(AddresseeError) as info:
        check(command, data)
    err = info.value
    assert "\n" not in str(err), str(err)
    assert err.where == key or err.where.startswith((f"{key}.", f"{key}[")), (key, str(err))
    return err


def bad_values(what: Check | Variants) -> tuple:
    if isinstance(what, Check):
        return what.wrong, what.bad
    return "abc", {"bogus": 1}  # a block given as a string; an unknown key, or an unknown variant


@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_key_refuses_a_wrong_type_and_a_bad_value_in_one_line(composed, command):
    keys, tries = set(), 0
    for data in composed[command]:
        check(command, data)  # the defaults pass: YAML states every key
        for key, what, _required in leaves(COMMANDS[command], data):
            for value in bad_values(what):
                refused(command, assign(data, key, value), key)
                tries += 1
            keys.add(key)
    print(f"{command}: {len(keys)} keys in {len(composed[command])} configs, {tries} bad values refused")
    assert len(keys) >= KEYS[command]  # the walk reaches every key (a smaller number: a key is no longer tried)


@pytest.mark.parametrize("command", list(COMMANDS))
def test_a_key_left_out_of_the_yaml_is_refused(composed, command):
    """A schema field without its default in conf/ is an error, not a silent default."""
    for data in composed[command]:
        for key, _what, required in leaves(COMMANDS[command], data):
            if required:
                err = refused(command, assign(data, key, DELETE), key)
                assert err.where == key and err.problem.startswith("is missing"), str(err)


@pytest.mark.parametrize(
    ("command", "key", "nearest"),
    [
        ("train", "trainer.precison", "trainer.precision"),
        ("train", "data.synthetic.sclae", "data.synthetic.scale"),
        ("train", "seeed", "seed"),
        ("preprocess", "pose.mediapipe.max_peple", "pose.mediapipe.max_people"),
        ("estimate", "thread", "threads"),
        ("explain", "step", "steps"),
        ("export", "fromat", "format"),
        ("report", "--sweeps", "--sweep"),
    ],
)
def test_an_unknown_key_names_the_nearest(composed, command, key, nearest):
    with pytest.raises(AddresseeError) as info:
        check(command, assign(composed[command][0], key, 1))
    assert str(info.value) == f"{key}: is not a key of {command}; did you mean {nearest}?"


@pytest.mark.parametrize(
    ("command", "overrides", "message"),
    [
        ("train", ["trainer.precison=bf16"],
         "trainer.precison: is not a key of train; did you mean trainer.precision?"),
        ("train", ["traner.precision=bf16"], "traner: is not a key of train; did you mean trainer?"),
        ("train", ["fusion=late", "model.temporal.face_hiden=3"],  # the parts' keys, as chosen
         "model.temporal.face_hiden: is not a key of train; did you mean model.temporal.face_hidden?"),
        ("estimate", ["run=r", "thread=2"], "thread: is not a key of estimate; did you mean threads?"),
        ("train", ["fusion=bogus"],
         "fusion=bogus: is not an option of fusion; expected one of face, intermediate, late, pose"),
        ("train", ["model=bogus"], "model=bogus: is not an option of model; expected one of fvp_only, gru_only, iae, "
                                   "no_fvp, no_gru, no_vit, paper2023, vit_only, xae"),
        ("train", ["model=xae", "fusion=late"],
         "fusion: is not a group of this config: another choice made (such as model=) leaves it out"),
    ],
)  # fmt: skip
def test_a_config_that_does_not_compose_is_one_line(command, overrides, message):
    """What `one_line_errors` prints for a command line that Hydra cannot compose (the same function)."""
    from addressee.config import CONFIG_NAMES

    with pytest.raises(AddresseeError) as info:
        compose(overrides, CONFIG_NAMES[command])
    assert str(info.value) == message


@pytest.mark.parametrize(
    ("command", "overrides", "message"),
    [
        ("train", ["trainer.precision=float8"], "trainer.precision: is 'float8'; expected 32-true, bf16-mixed"),
        ("train", ["trainer.limit_val_batches=1.5"], "trainer.limit_val_batches: must be a number of batches ≥ 0"),
        ("train", ["data=store"], "data.path: is required with data=store (data.path=DIR)"),
        ("train", ["fusion.name=bogus"], "fusion.name: is 'bogus'; expected face, intermediate, late or pose"),
        ("train", ["data.labeling=binary"], "data.labeling: is 'binary' but the head is 'three_class'"),
        ("train", ["+trainer.gradient_clip_val=-1"], "trainer.gradient_clip_val: must be a gradient norm"),
        ("estimate", ["threads=abc"], "threads: must be a whole number ≥ 1 or null, not 'abc'"),
        ("estimate", ["max_seconds=-5"], "max_seconds: must be a number of seconds > 0 or null, not -5"),
        ("estimate", ["utterances=u.csv"], "speaker: give at most one: an utterance CSV"),
        ("estimate", ["speaker=middle"], "speaker: is 'middle'; expected left, right or alone or null"),
        ("estimate", ["speaker=null", "labels=u.csv", "speech.cues=ears"], "speech.cues: is 'ears'; expected auto"),
        ("speakers", ["speech.voice.offset=0.9"], "speech.voice.offset: is 0.9: the offset threshold must be above"),
        ("speakers", ["speech.direction.microphones=[[0,0,0]]"], "speech.direction.microphones: must be a microphone"),
        ("estimate", ["pose.dir=null"], "pose.dir: is not set: pose.source=openpose reads an OpenPose JSON folder"),
        ("explain", ["steps=abc"], "steps: must be a number of integration steps ≥ 1, not 'abc'"),
        ("explain", ["max_sequences=0"], "max_sequences: must be a number of sequences ≥ 1 or null, not 0"),
        ("export", ["format=torchscript", "quantize=int8"], "quantize: int8 is ONNX Runtime's quantisation"),
        ("preprocess", ["jobs=0"], "jobs: must be a number of processes ≥ 1, not 0"),
    ],
)
def test_what_the_user_reads(command, overrides, message):
    name = "config" if command == "train" else command
    with pytest.raises(AddresseeError) as info:
        check(command, compose([*COMPOSITIONS[command][0], *overrides], name))
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


def test_a_required_key_not_given_says_how_to_give_it():
    with pytest.raises(AddresseeError, match=r"^run: is required: give it on the command line \(run=…\)$"):
        check("export", compose(["out=/out"], "export"))


def test_the_names_listed_by_hand_are_the_codes():
    import lightning
    from lightning.fabric.connector import _PRECISION_INPUT
    from lightning.pytorch.accelerators import AcceleratorRegistry

    from addressee.models.assembly import FUSIONS as CODE_FUSIONS
    from addressee.models.assembly import build_model

    assert FUSIONS == CODE_FUSIONS == ("face", "intermediate", "late", "pose")
    assert set(get_args(Precision)) == {p for group in get_args(_PRECISION_INPUT) for p in get_args(group)}
    assert set(get_args(Accelerator)) == AcceleratorRegistry.available_accelerators() | {"auto", "gpu"}
    set_by_the_run = {"self", "callbacks", "logger", "default_root_dir", "enable_checkpointing"}
    trainer_arguments = set(inspect.signature(lightning.Trainer.__init__).parameters) - set_by_the_run
    ours = {"channels_last", "keep_freed_memory", "bf16_where_native", "fill_uninitialized_memory"}
    assert set(Trainer.model_fields) == trainer_arguments | ours
    modules = {name for name, _ in build_model("intermediate", "binary", image_size=26).named_modules()}
    assert set(get_args(NetworkPart)) <= modules  # each part an optimiser group may name is a module
    assert {p.split(".")[0] for p in get_args(NetworkPart)} == {n for n in modules if n and "." not in n}


def test_fields_state_no_defaults_but_lightnings():
    """YAML is the one place defaults are stated: a schema field is required unless it is an argument of a
    Lightning or torch class that our YAML leaves to that class (then its schema default is None)."""
    seen, todo = set(), list(COMMANDS.values())
    while todo:
        model = todo.pop()
        if model in seen:
            continue
        seen.add(model)
        for name, info in model.model_fields.items():
            if not info.is_required():
                assert info.default is None, f"{model.__name__}.{name}"
            for arg in (info.annotation, *get_args(info.annotation), *info.metadata):
                variants = arg if isinstance(arg, Variants) else None
                if isinstance(arg, type) and hasattr(arg, "model_fields"):
                    todo.append(arg)
                for inner in get_args(arg):
                    meta = getattr(inner, "__metadata__", ())
                    variants = next((m for m in meta if isinstance(m, Variants)), variants)
                if variants is not None:
                    todo.extend(variants.members.values())
    assert len(seen) > 30


# ------------------------------------------------------------------------ the commands, end to end


def run(*command: str, tmp_path) -> subprocess.CompletedProcess:
    env = {**__import__("os").environ, "ADDRESSEE_OUTPUTS": str(tmp_path)}
    return run_python(*command, env=env, cwd=PROJECT_DIR)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("command", "message"),
    [
        (["-m", "addressee.estimate", "run=X", "video=Y", "out=Z", "threads=abc"], "error: threads: must be"),
        (["-m", "addressee.estimate", "run=X", "video=Y", "out=Z", "speaker=left", "pose.dir=P", "max_seconds=-5"],
         "error: max_seconds: must be a number of seconds > 0 or null, not -5"),
        (["-m", "addressee.explain", "run=X", "steps=abc"], "error: steps: must be"),
        (["-m", "addressee.explain", "run=X", "max_sequences=0"], "error: max_sequences: must be"),
        (["train.py", "trainer.precision=float8"], "error: trainer.precision: is 'float8'; expected"),
        (["train.py", "trainer.precison=bf16"],
         "error: trainer.precison: is not a key of train; did you mean trainer.precision?"),
        (["-m", "addressee.preprocess", "corpus.root=C", "output=S", "pose.mediapipe.max_peple=1"],
         "error: pose.mediapipe.max_peple: is not a key of preprocess; did you mean pose.mediapipe.max_people?"),
    ],
)  # fmt: skip
def test_faults_are_one_line_and_exit_2(tmp_path, command, message):
    done = run(*command, tmp_path=tmp_path)
    assert done.returncode == 2, done.stderr[-3000:]
    assert done.stderr.strip().count("\n") == 0 and done.stderr.startswith(message), done.stderr[-3000:]


def test_the_model_schema_names_the_code_s_parts():
    from addressee.models.assembly import PARTS, build_network

    assert set(PARTS) < set(Model.model_fields)
    modules = {name for name, _ in build_network(compose(["model=xae"]), check_only=True).named_modules()}
    assert set(get_args(NetworkPart)) <= modules
