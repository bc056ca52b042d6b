"""Grouping runs into variants by their overrides and saved configs, and naming the variants.

What makes a run's identity and how a variant is named: `docs/design.md` §10.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field

from omegaconf import DictConfig, OmegaConf

from ahc.config import CONFIG_MODULE, CONFIG_NAME, compose, derived_choice
from ahc.report.discovery import Run
from ahc.report.paper import PAPER_ORDER, PAPER_VARIANTS
from ahc.report.settings import ALWAYS_IGNORED

# The groups that the paper's names are about, shown first in a built name.
NAMED_GROUPS = ("curriculum", "gate", "payload")
# Groups whose options record their own name as `<group>.name` in the composed config: where
# the choices are recomposed, a run's saved config says which option it really trained with
# (a preset may since have changed, as variant=wtw's payload did).
SELF_NAMED_GROUPS = ("curriculum", "payload")
# A key that a run's config does not have (e.g. an Elo key in a grid run).
ABSENT = "-"
# The identity key that sets an unfinished run apart from its finished seeds
# (report.require_complete): its policy is not the variant's final one.
UNFINISHED = "(unfinished)"


@dataclass
class Variant:
    name: str
    identity: dict[str, str]  # key -> displayed value, over every compared key
    canon: dict[str, str]  # key -> comparable value
    runs: list[Run] = field(default_factory=list)

    @property
    def seeds(self) -> list:
        return sorted((r.seed for r in self.runs), key=str)

    @property
    def evaluated(self) -> int:
        """How many of its runs have eval results."""
        return sum(1 for r in self.runs if r.eval)


def _matches(key: str, prefixes) -> bool:
    return any(key == p or key.startswith(f"{p}.") or key.startswith(f"{p}/") for p in prefixes)


def _split(override: str) -> tuple[str, str]:
    key, _, value = override.partition("=")
    return key.lstrip("+~"), (value if "=" in override else "<deleted>")


@functools.cache
def _parser():
    from hydra.core.override_parser.overrides_parser import OverridesParser

    return OverridesParser.create()


def _canon(value) -> str:
    """A comparable form of a value: ``16`` in one run's overrides equals ``16`` read from
    another run's config, ``[32,16]`` equals ``[32, 16]``."""
    if isinstance(value, str):
        try:
            value = _parser().parse_override(f"k={value}").value()
        except Exception:
            return value
    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value, resolve=False)
    try:
        return json.dumps(value, sort_keys=True)
    except TypeError:
        return str(value)


def _display(value) -> str:
    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value, resolve=False)
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list | dict):
        return json.dumps(value).replace(" ", "")
    return str(value)


class Namer:
    """Computes identities (composing configs where Hydra's choices were not saved)."""

    def __init__(self, defaults: DictConfig, default_choices: dict[str, str], ignore: tuple[str, ...]):
        self.defaults, self.default_choices = defaults, default_choices
        self.ignore = (*ALWAYS_IGNORED, *ignore)
        self._composed: dict[tuple[str, ...], dict[str, str]] = {}
        self._defaults: dict[tuple[str, ...], dict[str, str]] = {}
        self._paper: dict[str, dict[str, str]] | None = None

    def choices(self, run: Run) -> dict[str, str]:
        if run.choices is not None:
            return run.choices
        # `group=option` (a `+group=` of an older conf/ would clash with today's default)
        groups = tuple("=".join(kv) for kv in map(_split, run.overrides) if kv[0] in self.default_choices)
        if groups not in self._composed:
            try:
                self._composed[groups] = compose_choices(list(groups))
            except Exception:  # an option since removed from conf/: take the override literally
                self._composed[groups] = {**self.default_choices, **dict(_split(o) for o in groups)}
        choices = dict(self._composed[groups])
        for group in SELF_NAMED_GROUPS:
            saved = (
                None if run.config is None else OmegaConf.select(run.config, f"{group}.name", default=None)
            )
            if group in choices and isinstance(saved, str):
                choices[group] = saved
        return choices

    def identity(self, run: Run) -> dict[str, tuple[str, str]]:
        """key -> (canonical, displayed) over the compared groups and plain overrides."""
        out = {}
        choices = self.choices(run)
        for group, choice in choices.items():
            if not _matches(group, self.ignore):
                out[group] = (choice, choice)
        for o in run.overrides:
            key, value = _split(o)
            if key in choices or "/" in key or _matches(key, self.ignore):
                continue
            out[key] = (_canon(value), value)
        return out

    def config(self, run: Run) -> dict[str, str]:
        """The run's saved config, flat (dotted keys, lists as values), its ignored keys left out;
        a key it lacks at today's default for its group choices (a key added since keeps the
        old behaviour at its default)."""
        choices = tuple(
            f"{g}={c}"
            for g, c in sorted(self.choices(run).items())
            if g in self.default_choices and "/" not in g
        )
        if choices not in self._defaults:
            try:
                self._defaults[choices] = _flat(compose_config(list(choices)), self.ignore)
            except Exception:  # an option since removed from conf/: no defaults to fill in
                self._defaults[choices] = {}
        saved = {} if run.config is None else _flat(run.config, self.ignore)
        return {**self._defaults[choices], **saved}

    def paper_config(self, paper: str) -> dict[str, str]:
        """The flat config of the conf/variant/ option that is the paper's ``paper`` variant."""
        if self._paper is None:
            import importlib.resources

            self._paper = {}
            files = importlib.resources.files(CONFIG_MODULE).joinpath("variant").iterdir()
            for option in sorted(f.name.removesuffix(".yaml") for f in files if f.name.endswith(".yaml")):
                try:
                    choices = compose_choices([f"variant={option}"])
                    name = PAPER_VARIANTS.get(tuple(choices.get(g) for g in NAMED_GROUPS))
                    if name is not None and name not in self._paper:
                        self._paper[name] = _flat(compose_config([f"variant={option}"]), self.ignore)
                except Exception:  # an option that does not compose: not a paper variant
                    continue
        return self._paper.get(paper, {})

    def default(self, key: str) -> str | None:
        if key in self.default_choices:
            return self.default_choices[key]
        value = OmegaConf.select(self.defaults, key, default=None)
        return None if value is None else _canon(value)


def _flat(cfg: DictConfig, ignore) -> dict[str, str]:
    """``cfg``'s values by dotted key (a list is one value), canonical, ``ignore``'s keys out."""
    out: dict[str, str] = {}

    def walk(node, prefix: str) -> None:
        for k in node.keys():
            key = f"{prefix}{k}"
            if _matches(key, ignore):
                continue
            child = node._get_node(k)
            if isinstance(child, DictConfig) and not child._is_none() and not child._is_missing():
                walk(child, f"{key}.")
            else:
                out[key] = _canon(
                    OmegaConf.to_container(child) if OmegaConf.is_config(child) else child._value()
                )

    walk(cfg, "")
    return out


def compose_config(overrides: list[str]) -> DictConfig:
    """The config ``overrides`` compose to with the current ``conf/`` (unchecked)."""
    return compose(overrides, check=False)


def _from_config(run: Run, key: str, namer: Namer) -> tuple[str, str]:
    """(canonical, displayed) value of ``key`` in the run's config (today's default for its group
    choices where the config lacks it); (ABSENT, ABSENT) where neither has it."""
    value = OmegaConf.select(run.config, key, default=None) if run.config is not None else None
    if value is not None:
        return _canon(value), _display(value)
    canon = namer.config(run).get(key)
    if canon is None:
        return ABSENT, ABSENT
    try:
        return canon, _display(json.loads(canon))
    except ValueError:
        return canon, canon


def split_by_config(runs: list[Run], idents: list[dict], namer: Namer) -> None:
    """Runs that share an identity but whose saved configs differ (a preset or a default changed
    between them, a key set some other way than by an override): each key that differs joins the
    identity of every run of the group, so that they become variants of their own."""
    groups: dict[tuple, list[int]] = {}
    for i, ident in enumerate(idents):
        groups.setdefault(tuple(sorted((k, v[0]) for k, v in ident.items())), []).append(i)
    for members in groups.values():
        if len(members) < 2:
            continue
        flats = [namer.config(runs[i]) for i in members]
        for key in sorted({k for f in flats for k in f}):
            if len({f.get(key, ABSENT) for f in flats}) > 1:
                for i in members:
                    idents[i][key] = _from_config(runs[i], key, namer)


def compose_choices(overrides: list[str]) -> dict[str, str]:
    """Hydra's group choices for ``overrides`` composed with the current ``conf/``."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
            cfg = hydra_compose(config_name=CONFIG_NAME, overrides=overrides, return_hydra_config=True)
    finally:
        GlobalHydra.instance().clear()
    return {str(k): str(v) for k, v in cfg.hydra.runtime.choices.items() if not derived_choice(k)}


def group_variants(runs: list[Run], namer: Namer, *, split_unfinished: bool = True) -> list[Variant]:
    """Variants (with their runs), the paper's first in its order, then by name.

    With ``split_unfinished`` the runs that stopped before their ``train.iterations`` form
    variants of their own, named "… (unfinished)": reported, never averaged with finished seeds.
    """
    idents = [namer.identity(r) for r in runs]
    split_by_config(runs, idents, namer)
    for run, ident in zip(runs, idents, strict=True):
        if split_unfinished and not run.complete:
            ident[UNFINISHED] = ("true", "true")
    keys = list(dict.fromkeys(k for ident in idents for k in ident))
    for run, ident in zip(runs, idents, strict=True):
        for key in keys:  # a key another run overrides: this run's value from its config
            if key not in ident:
                ident[key] = (ABSENT, ABSENT) if key == UNFINISHED else _from_config(run, key, namer)
    groups: dict[tuple, list[int]] = {}
    for i, ident in enumerate(idents):
        groups.setdefault(tuple((k, ident[k][0]) for k in keys), []).append(i)
    reps = [idents[members[0]] for members in groups.values()]
    differing = differing_keys([{k: v[0] for k, v in rep.items()} for rep in reps])

    variants = []
    for members, rep in zip(groups.values(), reps, strict=True):
        name = _name(rep, differing, namer)
        shown, canon = {k: rep[k][1] for k in keys}, {k: rep[k][0] for k in keys}
        variants.append(Variant(name, shown, canon, [runs[i] for i in members]))
    _dedupe(variants, differing)
    order = {n: i for i, n in enumerate(PAPER_ORDER)}
    variants.sort(key=lambda v: (order.get(v.name, len(order)), v.name))
    return variants


def differing_keys(canons: list[dict[str, str]]) -> list[str]:
    """Keys whose values are not the same in every variant; the named groups first."""
    keys = list(dict.fromkeys(k for c in canons for k in c))
    out = [k for k in keys if len({c.get(k) for c in canons}) > 1]
    return sorted(out, key=lambda k: (NAMED_GROUPS.index(k) if k in NAMED_GROUPS else len(NAMED_GROUPS), k))


def _name(rep: dict[str, tuple[str, str]], differing: list[str], namer: Namer) -> str:
    base = _base_name(rep, [k for k in differing if k != UNFINISHED], namer)
    return f"{base} {UNFINISHED}" if rep.get(UNFINISHED, (ABSENT,))[0] != ABSENT else base


def _base_name(rep: dict[str, tuple[str, str]], differing: list[str], namer: Namer) -> str:
    paper = PAPER_VARIANTS.get(tuple(rep.get(g, (None,))[0] for g in NAMED_GROUPS))
    # Keys at their default, or absent from this run's config (an Elo key of a grid run), are
    # not what sets this variant apart.
    shown = [k for k in differing if rep[k][0] not in (namer.default(k), ABSENT)]
    if paper is not None:
        # Nor a value the paper variant's own file sets (WTW's success.rule=wtw).
        own = namer.paper_config(paper)
        extra = [k for k in shown if k not in NAMED_GROUPS and rep[k][0] != own.get(k)]
        return paper + (f" ({', '.join(f'{k}={rep[k][1]}' for k in extra)})" if extra else "")
    if not shown:  # not a paper variant and nothing differs from the default: say what it is
        shown = [g for g in NAMED_GROUPS if g in rep]
    return ", ".join(f"{k}={rep[k][1]}" for k in shown)


def _dedupe(variants: list[Variant], differing: list[str]) -> None:
    """Two variants can only share a name if values display alike; spell those out in full."""
    seen: dict[str, int] = {}
    for v in variants:
        seen[v.name] = seen.get(v.name, 0) + 1
    for v in variants:
        if seen[v.name] > 1:
            v.name = ", ".join(f"{k}={v.identity[k]}" for k in differing) or v.name


def gate_twin(variant: Variant, variants: list[Variant], gate: str = "off") -> Variant | None:
    """The variant identical to ``variant`` but with the gate option ``gate``: ``off`` (its
    ablation) for a variant with r_en in the reward (``on``, ``reward_only``); ``reward_only``
    (the same reward, no energy test) for one with the gate ``on``."""
    mine = variant.canon.get("gate")
    if mine == gate or mine not in ("on", "reward_only") or (gate == "reward_only" and mine != "on"):
        return None
    want = {**variant.canon, "gate": gate}
    return next((v for v in variants if v.canon == want), None)
