"""The Optuna sweeper (hydra/sweeper=optuna, addressee/training/study.py): the search-space syntax, the
storage, a study resumed by a rerun, two sweeps adding to one study at once, pruning, a crashing trial, and
bad input refused in one line before anything is written."""

from __future__ import annotations

import subprocess
import time

import optuna
import pytest
from hydra.core.override_parser.overrides_parser import OverridesParser
from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution
from optuna.trial import TrialState
from sweeper import Sweeper

from addressee.errors import AddresseeError
from addressee.training import study
from addressee.training.trial import STATE_TAG, STUDY_TAG, TRIAL_TAG

# ------------------------------------------------------------------ the search space and the storage


def test_the_search_space_reads_hydra_optuna_sweepers_syntax():
    params = {
        "a": "choice(256, 512)",
        "b": "tag(log, interval(1e-4, 1e-2))",
        "c": "int(interval(1, 8))",
        "d": "range(1, 9, step=2)",
        "e": "range(0.1, 0.4, step=0.1)",
        "f": "tag(log, int(interval(1, 64)))",
        "g": "7",
    }
    space, fixed = study.search_space(params, ["fusion=pose", "a=choice(1,2,3)", "fold=0"])
    assert space["a"] == CategoricalDistribution([1, 2, 3])  # the command line wins over hydra.sweeper.params
    assert space["b"] == FloatDistribution(1e-4, 1e-2, log=True)
    assert space["c"] == IntDistribution(1, 8)
    assert space["d"] == IntDistribution(1, 7, step=2)
    assert isinstance(space["e"], FloatDistribution) and space["e"].step == pytest.approx(0.1)
    assert space["f"] == IntDistribution(1, 64, log=True)
    assert space["g"] == CategoricalDistribution([7])
    assert fixed == ["fusion=pose", "fold=0"]


@pytest.mark.parametrize(
    ("entry", "problem"),
    [
        ("interval(1e-4,", "does not parse"),
        ("interval(2, 1)", "empty interval"),
        ("tag(log, interval(0, 1))", "log scale but starts at 0"),
        ("range(5, 1)", "empty range"),
    ],
)
def test_a_search_space_entry_that_is_wrong_is_named(entry, problem):
    with pytest.raises(AddresseeError, match=problem) as caught:
        study.search_space({"optim.face.lr": entry}, [])
    assert caught.value.where == "hydra.sweeper.params.optim.face.lr"


@pytest.mark.parametrize(
    ("url", "problem"),
    [
        ("nosuch://x", "not a storage URL"),
        ("sqlite:///relative.db", "relative path"),
        ("sqlite:////proc/no-such-folder/s.db", "cannot make the folder"),
        ("journal:///", "journal:///<absolute path"),
        ("postgresql://localhost:1/x", "cannot be opened"),
    ],
)
def test_a_storage_that_cannot_be_opened_is_one_sentence(url, problem):
    with pytest.raises(AddresseeError, match=problem):
        study.open_storage(url)


def test_sampled_values_become_overrides_hydra_parses_back():
    parser = OverridesParser.create()
    for key, value in [("a", 0.00012345678901234), ("b", 256), ("c", "sqlite:////tmp/x y/s.db"), ("d", "pose")]:
        assert parser.parse_override(study.override_text(key, value)).value() == value


def test_a_journal_file_is_a_storage_too(tmp_path):
    storage = study.open_storage(f"journal:///{tmp_path / 'j.log'}")
    created = optuna.create_study(storage=storage, study_name="j")
    created.tell(created.ask({"x": FloatDistribution(0, 1)}), 1.0)
    assert len(optuna.load_study(study_name="j", storage=storage).trials) == 1


def test_a_trial_whose_process_is_gone_is_stale_and_a_live_one_is_not(tmp_path):
    s = optuna.create_study(storage=study.open_storage(f"sqlite:///{tmp_path / 's.db'}"))
    gone = subprocess.Popen(["true"])
    gone.wait()
    mine, theirs = s.ask(), s.ask()
    for trial, pid in ((mine, "1"), (theirs, str(gone.pid))):  # pid 1 is alive (and not ours)
        s._storage.set_trial_user_attr(trial._trial_id, study.OWNER_ATTR, f"{study.owner().split(':')[0]}:{pid}")
        s._storage.set_trial_user_attr(trial._trial_id, study.HEARTBEAT_ATTR, time.time())
    assert study.fail_stale(s) == [theirs.number]
    assert [t.state for t in s.trials] == [TrialState.RUNNING, TrialState.FAIL]
    assert study.counted(s) == 1


# ------------------------------------------------------------------ sweeps (python train.py -m sweep=optuna)


@pytest.fixture(scope="module")
def sweeper(tmp_path_factory, tiny_data_overrides) -> Sweeper:
    return Sweeper(tmp_path_factory.mktemp("optuna"), tiny_data_overrides)


def optuna_sweep(sweeper: Sweeper, name: str, *extra: str) -> list[str]:
    storage = f"sqlite:///{sweeper.root / name}.db"
    return [
        "sweep=optuna", f"sweep.name={name}", "sweep.folds=[0]", "fusion=pose",
        f"hydra.sweeper.storage={storage}", f"hydra.sweeper.study_name={name}", *extra,
    ]  # fmt: skip


def trials(sweeper: Sweeper, name: str) -> list:
    return optuna.load_study(study_name=name, storage=f"sqlite:///{sweeper.root / name}.db").trials


@pytest.mark.slow
def test_a_rerun_with_more_trials_runs_only_the_missing_ones(sweeper):
    """The issue's own check: n_trials=2, then the same command with n_trials=3, leaves 3 trials."""
    first = sweeper.run(*optuna_sweep(sweeper, "grow", "hydra.sweeper.n_trials=2"))
    assert first.returncode == 0, first.stderr[-3000:]
    assert [t.state for t in trials(sweeper, "grow")] == [TrialState.COMPLETE] * 2
    second = sweeper.run(*optuna_sweep(sweeper, "grow", "hydra.sweeper.n_trials=3"))
    assert second.returncode == 0, second.stderr[-3000:]
    assert "2 of 3 trials there" in second.stdout
    done = trials(sweeper, "grow")
    assert [t.state for t in done] == [TrialState.COMPLETE] * 3
    assert len({tuple(sorted(t.params.items())) for t in done}) == 3  # the rerun drew a new trial
    assert all(len(t.intermediate_values) == 1 for t in done)  # one epoch, reported to the study
    # every trial is an MLflow run nested under the sweep's parent, tagged with the study and trial
    client, parent, runs = sweeper.children("grow")
    assert sorted(r.data.tags[TRIAL_TAG] for r in runs) == ["0", "1", "2"]
    assert {r.data.tags[STUDY_TAG] for r in runs} == {"grow"}
    for run in runs:
        trial = done[int(run.data.tags[TRIAL_TAG])]
        assert run.data.metrics["val/loss"] == pytest.approx(trial.value, rel=1e-6)
        assert float(run.data.params["optim.other.lr"]) == pytest.approx(trial.params["optim.other.lr"])
    assert parent.data.tags[STUDY_TAG] == "grow"
    # the report adds the study: its trials, best trial and history
    report = sweeper.report("--sweep", "grow", "--out", str(sweeper.root / "report-grow"), "--no-log")
    assert report.returncode == 0, report.stderr[-3000:]
    markdown = (sweeper.root / "report-grow" / "report.md").read_text()
    best = min(done, key=lambda t: t.value)
    assert "### Optuna study `grow`" in markdown and "3 trials: 3 complete" in markdown
    assert f"Best: trial {best.number}, objective {best.value:.5g} (minimized)." in markdown
    assert (sweeper.root / "report-grow" / "optuna_history.png").stat().st_size > 10_000


@pytest.mark.slow
def test_two_sweeps_at_once_add_to_one_study_without_a_trial_too_many(sweeper):
    command = sweeper.command(*optuna_sweep(sweeper, "shared", "hydra.sweeper.n_trials=3"))
    both = [
        subprocess.Popen(command, env=sweeper.env, cwd=sweeper.root, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        for _ in range(2)
    ]
    outputs = [process.communicate(timeout=900) for process in both]
    for process, (_, err) in zip(both, outputs, strict=True):
        assert process.returncode == 0, err.decode()[-3000:]
    done = trials(sweeper, "shared")
    assert sorted(t.number for t in done) == [0, 1, 2]
    assert [t.state for t in done] == [TrialState.COMPLETE] * 3
    assert len({tuple(sorted(t.params.items())) for t in done}) == 3
    owners = {t.user_attrs[study.OWNER_ATTR] for t in done}
    assert len(owners) == 2, "each process should have run at least one of the trials"


@pytest.mark.slow
def test_a_trial_the_pruner_stops_is_pruned_in_the_study_and_in_mlflow(sweeper):
    # every validation loss is above 0: the threshold pruner stops each trial after its first epoch
    result = sweeper.run(
        *optuna_sweep(sweeper, "pruned", "hydra.sweeper.n_trials=2", "hydra/sweeper/pruner=threshold"),
        "hydra.sweeper.pruner.upper=0.0",
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert [t.state for t in trials(sweeper, "pruned")] == [TrialState.PRUNED] * 2
    assert result.stdout.count(": pruned ") == 2
    _, _, runs = sweeper.children("pruned")
    assert len(runs) == 2
    assert {(r.info.status, r.data.tags.get(STATE_TAG)) for r in runs} == {("KILLED", "PRUNED")}
    assert not any("test/sequence/f1_weighted" in r.data.metrics for r in runs)  # stopped before testing


@pytest.mark.slow
def test_a_trial_that_crashes_is_marked_failed_and_the_sweep_goes_on(sweeper):
    # the tiny corpus has slots 0-2: fold 7 fails; the random sampler draws both choices in 4 trials
    result = sweeper.run(
        *optuna_sweep(sweeper, "crash", "hydra.sweeper.n_trials=4", "hydra/sweeper/sampler=random"),
        "sweep.folds=null", "fold=choice(0, 7)", "hydra/sweeper/pruner=none",
    )  # fmt: skip
    done = trials(sweeper, "crash")
    states = {t.params["fold"]: t.state for t in done}
    assert states == {0: TrialState.COMPLETE, 7: TrialState.FAIL}, [(t.params, t.state) for t in done]
    assert result.returncode == 1  # the sweep reports its failed runs at the end, as every sweep does
    assert "fold 7 does not exist" in result.stdout + result.stderr


@pytest.mark.slow
@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["hydra/sweeper/sampler=bogus"], "hydra/sweeper/sampler"),
        (["hydra/sweeper/pruner=bogus"], "hydra/sweeper/pruner"),
        (["hydra.sweeper.sampler._target_=optuna.samplers.Bogus"], "hydra.sweeper.sampler: optuna.samplers.Bogus"),
        (["+hydra.sweeper.params.seed='choice(1,'"], "hydra.sweeper.params.seed: does not parse"),
        (["optim.face.lrr=choice(1,2)"], "the search space: Could not override 'optim.face.lrr'"),
        (["hydra.sweeper.storage=nosuch://x"], "hydra.sweeper.storage: is 'nosuch://x'"),
        (["hydra.sweeper.direction=maximise"], "hydra.sweeper.direction: is 'maximise'; expected minimize or"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_nothing_written(sweeper, overrides, message):
    name = f"bad{abs(hash(tuple(overrides))) % 10_000}"
    result = sweeper.run(*optuna_sweep(sweeper, name), *overrides)
    assert result.returncode == 2, result.stderr[-3000:]
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], result.stderr
    assert not (sweeper.root / f"{name}.db").exists()
    assert "Traceback" not in result.stdout
