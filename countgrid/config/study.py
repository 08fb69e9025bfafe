"""The checks of what an experiment declares: its conditions (the run's one, or each study cell's and
stage's: input and output blocks, the gesture loop), and a study's block (conf/study/): its name, stages,
stage2 rates, claims, the paper's published values and the values a search found for its cells. A run
without a study is a study of one condition, so the condition's check lives here with the cells' and the
stages'; the keys every run has are countgrid.config.checks'."""

from __future__ import annotations

from omegaconf import DictConfig, ListConfig, OmegaConf

from countgrid.choices import CLAIM_SOURCES, INPUT_BLOCKS, LEVELS, MEASURES, OUTPUT_BLOCKS, STAGE_NETWORKS
from countgrid.config.inputs import cell_condition
from countgrid.config.values import (
    GESTURE_PADS,
    is_number,
    require_choice,
    require_name,
    require_positive,
    require_tau,
)
from countgrid.errors import ConfigError

CONDITION_KEYS = ("description", "inputs", "outputs", "loop")
STAGE_KEYS = CONDITION_KEYS + ("name", "data", "hidden", "lr", "length", "paper")
STAGE_DATA = ("recitation", "sub_epochs")


def validate_condition(key: str, condition, keys=CONDITION_KEYS) -> None:
    """A condition names its input and output blocks and whether the gesture loop exists."""
    if not isinstance(condition, DictConfig):
        raise ConfigError(key, condition, f"a condition is a mapping with keys {', '.join(keys)}")
    for name in condition:
        if name not in keys:
            raise ConfigError(f"{key}.{name}", name, f"unknown key; allowed keys: {', '.join(keys)}")
    for part, allowed in (("inputs", INPUT_BLOCKS), ("outputs", OUTPUT_BLOCKS)):
        blocks = condition.get(part)
        if not isinstance(blocks, ListConfig) or len(blocks) == 0:
            raise ConfigError(f"{key}.{part}", blocks, f"a non-empty list of: {', '.join(allowed)}")
        for block in blocks:
            require_choice(f"{key}.{part}", block, allowed)
        if len(set(blocks)) != len(blocks):
            raise ConfigError(f"{key}.{part}", list(blocks), "each block at most once")
    loop = condition.get("loop", False)
    if not isinstance(loop, bool):
        raise ConfigError(f"{key}.loop", loop, "true or false")
    if loop and "gestures" not in condition.outputs:
        raise ConfigError(f"{key}.loop", loop, "the gesture loop needs the gestures output block")


# What a claim's group may select its repetitions by (columns of results.csv).
GROUP_KEYS = ("cell", "gesture_pad", "study")


def require_study(cfg: DictConfig, choices: dict) -> None:
    """A study chosen (+study=mine) whose file declares no `study:` block would run the default condition."""
    if choices.get("study") and cfg.get("study") is None:
        raise ConfigError("study", choices["study"], f"study/{choices['study']}.yaml declares no study (a `study:` "
                          "block with name and cells, under `# @package _global_`)")


def validate_study(cfg: DictConfig) -> None:
    """A study's name, stages, claims, cells and the values a search found for them."""
    require_name("study.name", cfg.study.get("name"))
    cells = cfg.study.get("cells")
    if not isinstance(cells, DictConfig) or len(cells) == 0:
        raise ConfigError("study.cells", cells, "a non-empty mapping of cell name -> cell")
    stages = cfg.study.get("stages") or {}
    validate_stage2(cfg, stages)
    for name, stage in stages.items():
        key = f"study.stages.{name}"
        validate_condition(key, stage, STAGE_KEYS)
        require_choice(f"{key}.data", stage.get("data"), STAGE_DATA)
        for part, integer in (("hidden", True), ("lr", False), ("length", True)):
            require_positive(cfg, f"{key}.{part}", integer)
        validate_paper(f"{key}.paper", stage.get("paper"))
    validate_claims(cfg.study.get("claims") or [])
    for name, cell in cells.items():
        key = f"study.cells.{name}"
        require_name(key, name)
        validate_condition(f"{key}.condition", cell_condition(cfg, name, cell)[1])
        for stage in cell.get("pretrain") or []:
            require_choice(f"{key}.pretrain", stage, tuple(stages) or ("(no stages declared)",))
        if not cell.get("pretrain"):
            require_positive(cfg, f"{key}.hidden", integer=True)
        require_positive(cfg, f"{key}.lr", integer=False)
        if cell.get("sub_epochs") is not None:
            require_positive(cfg, f"{key}.sub_epochs", integer=True)
        if cell.get("tau") is not None:
            require_tau(cfg, f"{key}.tau")
        validate_paper(f"{key}.paper", cell.get("paper"))
    validate_tuned(cfg, cells)


def validate_stage2(cfg: DictConfig, stages) -> None:
    """Study 2's stage2 block: the stages' order in a pre-trained network, and the rates a cell can take
    (checked before any cell's lr reads them)."""
    node = cfg.study.get("stage2")
    if node is None:
        return
    if not isinstance(node, DictConfig) or (unknown := set(node) - {"order", "lr", "rates", "stage_networks"}):
        raise ConfigError("study.stage2" + (f".{sorted(unknown)[0]}" if isinstance(node, DictConfig) else ""),
                          node, "a mapping with order, lr, rates and stage_networks")
    if node.get("stage_networks") is not None:
        require_choice("study.stage2.stage_networks", node.stage_networks, STAGE_NETWORKS)
    order = node.get("order")
    if order is not None:
        for stage in order if isinstance(order, ListConfig) else []:
            require_choice("study.stage2.order", stage, tuple(stages) or ("(no stages declared)",))
        if not isinstance(order, ListConfig) or len(set(order)) != len(order):
            raise ConfigError("study.stage2.order", order, f"a list of the study's stages, each once: "
                              f"{', '.join(stages)}")
    if node.get("lr") is not None:
        require_positive(cfg, "study.stage2.lr", integer=False)
    rates = node.get("rates")
    if rates is not None:
        if not isinstance(rates, DictConfig) or len(rates) == 0:
            raise ConfigError("study.stage2.rates", rates, "a mapping of rate name -> learning rate")
        for key, choice in (cfg.get("pretrained_lr") or {}).items():
            require_choice(f"pretrained_lr.{key}", choice, tuple(rates))


def _mean_sd(key: str, value) -> None:
    """A published value: [mean, SD] in percent, or null where the paper gives none."""
    if value is None:
        return
    if not (isinstance(value, ListConfig) and len(value) == 2 and all(map(is_number, value)) and value[1] >= 0):
        shown = OmegaConf.to_container(value) if isinstance(value, (DictConfig, ListConfig)) else value
        raise ConfigError(key, shown, "[mean, SD]: two numbers (percent, SD >= 0), or null where the paper gives none")


def validate_paper(key: str, node) -> None:
    """A cell's or stage's published values: measure -> [mean, SD] | null, or one per padding
    ({stay: [...], base: [...]})."""
    if node is None:
        return
    if not isinstance(node, DictConfig):
        raise ConfigError(key, OmegaConf.to_container(node) if isinstance(node, ListConfig) else node,
                          f"a mapping of measure ({', '.join(MEASURES)}) -> [mean, SD], or null")
    for measure, value in node.items():
        require_choice(key, measure, MEASURES)
        if isinstance(value, DictConfig):
            for pad, pair in value.items():
                require_choice(f"{key}.{measure}", pad, GESTURE_PADS)
                _mean_sd(f"{key}.{measure}.{pad}", pair)
        else:
            _mean_sd(f"{key}.{measure}", value)


def validate_claims(claims) -> None:
    """Each claim: an id of its own, a measure, what is expected at which level, two different groups."""
    ids = set()
    for i, claim in enumerate(claims):
        key = f"study.claims[{i}]"
        if not claim.get("id"):
            raise ConfigError(f"{key}.id", claim.get("id"), "each claim needs an id of its own, e.g. count_c8_gt_c1")
        if claim.id in ids:
            raise ConfigError(f"{key}.id", claim.id, "another claim has this id; each claim's is its own")
        ids.add(claim.id)
        require_choice(f"{key}.measure", claim.get("measure"), MEASURES)
        require_choice(f"{key}.expect", claim.get("expect"), LEVELS)
        require_choice(f"{key}.source", claim.get("source", "user"), CLAIM_SOURCES)
        if not (isinstance(claim.get("alpha"), float) and 0 < claim.alpha < 1):
            raise ConfigError(f"{key}.alpha", claim.get("alpha"), "a significance level between 0 and 1")
        if claim.get("paper_p") is not None and not 0 <= claim.paper_p <= 1:
            raise ConfigError(f"{key}.paper_p", claim.paper_p, "the p the paper reports: a number in [0, 1], or null")
        for group in ("a", "b"):
            node = claim.get(group)
            if not isinstance(node, DictConfig) or "cell" not in node:
                raise ConfigError(f"{key}.{group}", node, "a mapping naming at least a cell")
            for part, value in node.items():
                require_choice(f"{key}.{group}", part, GROUP_KEYS)
                if not isinstance(value, (str, int)) or isinstance(value, bool):
                    raise ConfigError(f"{key}.{group}.{part}", value, "one name (a cell, a padding or a study)")
            if node.get("gesture_pad") is not None:
                require_choice(f"{key}.{group}.gesture_pad", node.gesture_pad, GESTURE_PADS)
        if claim.a == claim.b:
            raise ConfigError(f"{key}.b", OmegaConf.to_container(claim.b), "the same group as a; a claim compares two")


def validate_tuned(cfg: DictConfig, cells) -> None:
    """hparams=tuned: what a search wrote (sweeps/hparams/), for cells of this study."""
    tuned_key = f"tuned.study{cfg.study.name}.cells"
    try:
        tuned = OmegaConf.select(cfg, tuned_key)
    except Exception:  # noqa: BLE001 - a node on the way is not a mapping (tuned: is free-form)
        raise ConfigError(f"tuned.study{cfg.study.name}", OmegaConf.select(cfg, f"tuned.study{cfg.study.name}"),
                          "a mapping cells: {cell: {lr, hidden}}, as countgrid.tune writes it") from None
    if tuned is None:
        return
    if not isinstance(tuned, DictConfig):
        raise ConfigError(tuned_key, tuned, "a mapping of cell -> {lr, hidden}, as countgrid.tune writes it")
    for name, found in tuned.items():
        require_choice(f"{tuned_key}", name, tuple(cells))
        if not isinstance(found, DictConfig) or set(found) - {"lr", "hidden"}:
            raise ConfigError(f"{tuned_key}.{name}", found, "a mapping with lr and/or hidden")
        for part, integer in (("lr", False), ("hidden", True)):
            if part in found:
                require_positive(cfg, f"{tuned_key}.{name}.{part}", integer)
