"""`python -m addressee.report` (argparse): its options, named as typed (`--tracking-uri`)."""

from pydantic import Field

from addressee.schemas.fields import Flag, ListOf, Maybe, Schema, Text

Name = Text("a name")


class Report(Schema):
    sweep: ListOf(Name, "a list of sweep names", empty=False) = Field(alias="--sweep")
    experiment: Text("an experiment name") = Field(alias="--experiment")
    tracking_uri: Maybe(Text("a tracking URI")) = Field(alias="--tracking-uri")
    out: Maybe(Text("a folder")) = Field(alias="--out")
    by: ListOf(Text("a run param (fusion, model.merge.pose_repeat, …)"), "a list of run params", empty=False) = Field(
        alias="--by"
    )
    no_log: Flag() = Field(alias="--no-log")


def options(namespace: dict) -> dict:
    """argparse's names (`tracking_uri`) as the options are typed (`--tracking-uri`)."""
    return {"--" + key.replace("_", "-"): value for key, value in namespace.items()}
