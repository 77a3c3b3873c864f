"""The building blocks of the schemas: one `Check` per kind of value (a whole number in a range, one of
some names, a path, …), each with the sentence a refused value gets and two values it refuses — one of the
wrong type, one of the right type out of range — which the tests try on every key (tests/test_schemas.py).

A schema field is `name: Whole(1, "a number of sequences ≥ 1")`: the type says what is allowed, never
what the default is (the defaults live in conf/, once)."""

from collections.abc import Callable, Iterator
from typing import Annotated, Any, Union, cast, get_args

from pydantic import BaseModel, ConfigDict, Discriminator, Field, PlainValidator, Tag, create_model
from pydantic_core import PydanticCustomError

#: The error type of every refusal written here (pydantic's own errors are worded in schemas/__init__.py).
ERROR = "addressee"


class Schema(BaseModel):
    """A block of config keys: every key given (no defaults here) and no other key."""

    model_config = ConfigDict(extra="forbid", protected_namespaces=())


def shown(value: Any) -> str:
    """A value as the user typed it: YAML's true/false/null, strings quoted."""
    if value is None or isinstance(value, bool):
        return {None: "null", True: "true", False: "false"}[value]
    return repr(value)


def refuse(problem: str, key: str | None = None) -> PydanticCustomError:
    """A refusal; `key` names the key below the checked one that is wrong (a mapping's entry, or the key of
    a block that a cross-field rule refuses)."""
    return PydanticCustomError(ERROR, "{problem}", {"problem": problem, "key": key})


class Check:
    """One kind of value: `accepts(value)`, the phrase `what` it must be, and two values it refuses.
    A choice is refused as "is 'x'; expected a or b", anything else as "must be <what>, not 'x'";
    `special(value)` may word a case of its own (None: the usual sentence)."""

    def __init__(self, what: str, accepts: Callable[[Any], bool], wrong: Any, bad: Any, choice: bool = False,
                 special: Callable[[Any], str | None] = lambda value: None):  # fmt: skip
        self.what, self.accepts, self.wrong, self.bad = what, accepts, wrong, bad
        self.choice, self.special = choice, special

    def problem(self, value: Any) -> str:
        if (special := self.special(value)) is not None:
            return special
        return f"is {shown(value)}; expected {self.what}" if self.choice else f"must be {self.what}, not {shown(value)}"

    def __call__(self, value: Any) -> Any:
        if not self.accepts(value):
            raise refuse(self.problem(value))
        return value

    def field(self) -> Any:
        return Annotated[Any, PlainValidator(self), self]


def is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def whole(minimum: int, what: str | None = None, maximum: int | None = None) -> Check:
    what = what or f"a whole number ≥ {minimum}" + (f" and ≤ {maximum}" if maximum is not None else "")
    accepts = lambda v: is_int(v) and v >= minimum and (maximum is None or v <= maximum)  # noqa: E731
    return Check(what, accepts, "abc", minimum - 1)


def Whole(minimum: int, what: str | None = None, maximum: int | None = None) -> Any:  # noqa: N802
    """A whole number ≥ `minimum` (and ≤ `maximum`): 2.5, "3" and true are refused."""
    return whole(minimum, what, maximum).field()


def Number(what: str, ge: float | None = None, gt: float | None = None, le: float | None = None) -> Any:  # noqa: N802
    """A number, whole or not, within the bounds given."""

    def accepts(v: Any) -> bool:
        return is_number(v) and (ge is None or v >= ge) and (gt is None or v > gt) and (le is None or v <= le)

    below, above = (ge - 1) if ge is not None else gt, (le + 1) if le is not None else None
    bad = below if below is not None else above if above is not None else [1]  # unbounded: a list is bad
    return Check(what, accepts, "abc", bad).field()


def Probability() -> Any:  # noqa: N802
    return Number("a probability from 0 to 1", ge=0, le=1)


def Flag() -> Any:  # noqa: N802
    """true or false, nothing else (not 1, not "yes": a typo must not be read as true)."""
    return Check("true or false", lambda v: isinstance(v, bool), "maybe", 1).field()


def same(value: Any, choice: Any) -> bool:
    return type(value) is type(choice) and value == choice  # true is not 1, 32 is not "32"


def alternatives(choices: tuple) -> str:
    names = list(dict.fromkeys(c if isinstance(c, str) else shown(c) for c in choices))  # 32 and "32" once
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"


def choice(*choices: Any) -> Check:
    """One of `choices` (a Literal may be given for them)."""
    if len(choices) == 1 and get_args(choices[0]):
        choices = get_args(choices[0])
    accepts = lambda v: any(same(v, c) for c in choices)  # noqa: E731
    return Check(alternatives(choices), accepts, [choices[0]], "bogus", choice=True)


def Choice(*choices: Any) -> Any:  # noqa: N802
    return choice(*choices).field()


def text(what: str = "a non-empty string") -> Check:
    return Check(what, lambda v: isinstance(v, str) and v != "", [1, 2], {"a": 1})


def Text(what: str = "a non-empty string") -> Any:  # noqa: N802
    """A non-empty string (a path, a name, a URI). No value of the right type is bad, so both examples are
    of the wrong type."""
    return text(what).field()


def check_of(annotation: Any) -> Check:
    return next(m for m in annotation.__metadata__ if isinstance(m, Check))


def Maybe(annotation: Any) -> Any:  # noqa: N802
    """What `annotation` accepts, or null."""
    inner = check_of(annotation)
    return Check(f"{inner.what} or null", lambda v: v is None or inner.accepts(v), inner.wrong, inner.bad,
                 inner.choice, inner.special).field()  # fmt: skip


def ListOf(annotation: Any, what: str, empty: bool = True) -> Any:  # noqa: N802
    """A list whose every item `annotation` accepts (`empty`: whether [] is allowed)."""
    item = check_of(annotation)

    def accepts(v: Any) -> bool:
        return isinstance(v, list) and (empty or len(v) > 0) and all(item.accepts(x) for x in v)

    return Check(what, accepts, "abc" if not isinstance(item.bad, str) else 7, [item.bad]).field()


class Mapping(Check):
    """Free keys (speakers, tags) each mapped to a value `value` accepts; a wrong value is named by its key."""

    def __init__(self, value: Check, what: str):
        super().__init__(what, lambda v: isinstance(v, dict), "abc", {"x": value.bad})
        self.value = value

    def __call__(self, data: Any) -> Any:
        if not isinstance(data, dict):
            raise refuse(self.problem(data))
        for key, value in data.items():
            if not isinstance(key, str):
                raise refuse(f"has the key {shown(key)}; {self.what} has names as keys")
            if not self.value.accepts(value):
                raise refuse(self.value.problem(value), key)
        return data


def MappingOf(annotation: Any, what: str) -> Any:  # noqa: N802
    return Mapping(check_of(annotation), what).field()


class Blocks:
    """The metadata of `BlocksOf`: a mapping of names to blocks of one schema."""

    def __init__(self, schema: type[BaseModel]):
        self.schema = schema


def BlocksOf(schema: type[BaseModel]) -> Any:  # noqa: N802
    """A mapping of any names to blocks of `schema` (a model's optimiser groups, by name)."""
    return Annotated[dict[str, schema], Blocks(schema)]


class Loose(BaseModel):
    """A variant not known: only the key that tells the variants apart is checked (and refused)."""

    model_config = ConfigDict(extra="ignore", protected_namespaces=())


class Variants:
    """A block that is one of several schemas, told apart by `tag(block)` (its `name`, its `_target_`); an
    unknown one is refused on the key `key` that tells them apart, naming the known ones."""

    def __init__(self, key: str, members: dict[str, type[Schema]], tag: Callable[[dict], Any]):
        self.key, self.members, self.tag = key, members, tag
        known = choice(*(t for t in members if t))
        self.unknown = create_model("Unknown", __base__=Loose, tag=(known.field(), Field(alias=key)))

    def pick(self, value: Any) -> str:
        tag = self.tag(value) if isinstance(value, dict) else None
        return tag if isinstance(tag, str) and tag in self.members else "?"

    def schema(self, value: Any) -> type[BaseModel]:
        tag = self.pick(value)
        return self.members[tag] if tag != "?" else self.unknown

    def field(self, nullable: bool = False) -> Any:
        members = [Annotated[m, Tag(t)] for t, m in self.members.items()] + [Annotated[self.unknown, Tag("?")]]
        union = Annotated[Union[tuple(members)], Discriminator(self.pick), self]  # noqa: UP007
        return Union[union, None] if nullable else union  # noqa: UP007


def describe(model: type[BaseModel], key: str) -> Check | Variants | Blocks | type[BaseModel] | None:
    """What checks the key `key` (as written in the config: `_target_`) of the block `model`: a Check, a
    Variants, a block schema, or None when the block has no such key."""
    for name, info in model.model_fields.items():
        if (info.alias or name) != key:
            continue
        for annotation in (info, info.annotation, *get_args(info.annotation)):
            found = [m for m in getattr(annotation, "metadata", getattr(annotation, "__metadata__", ()))
                     if isinstance(m, Check | Variants | Blocks)]  # fmt: skip
            if found:
                return found[0]
            if isinstance(annotation, type) and issubclass(annotation, BaseModel):
                return annotation
    return None


def keys(model: type[BaseModel]) -> list[str]:
    """A block's keys as written in the config (`_target_`, not `target`)."""
    return [info.alias or name for name, info in model.model_fields.items()]


def required(model: type[BaseModel]) -> list[str]:
    """The keys a block must have: all, but the Lightning arguments our YAML leaves to Lightning."""
    return [info.alias or name for name, info in model.model_fields.items() if info.is_required()]


def leaves(
    model: type[BaseModel], data: dict, prefix: str = ""
) -> Iterator[tuple[str, Check | Variants | Blocks | type[BaseModel], bool]]:
    """Every leaf key of `data` (dotted), what checks it and whether it is required, following `data` into
    blocks, variants and mappings: the tests try bad values on each, so a new key is tried once it exists."""
    for key, value in data.items():
        what = describe(model, key)
        if what is None:
            raise KeyError(f"{prefix}{key}")
        must = key in required(model)
        if isinstance(what, Mapping) and isinstance(value, dict) and value:
            yield from ((f"{prefix}{key}.{name}", what.value, False) for name in value)
        elif isinstance(what, Blocks) and isinstance(value, dict) and value:
            for name, block in value.items():
                yield from leaves(what.schema, block, f"{prefix}{key}.{name}.")
        elif isinstance(what, Check) or not isinstance(value, dict) or not value:
            yield f"{prefix}{key}", what, must
        else:
            block = what.schema(value) if isinstance(what, Variants) else what
            yield from leaves(cast(type[BaseModel], block), value, f"{prefix}{key}.")
