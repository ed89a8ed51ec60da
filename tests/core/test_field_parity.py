"""One vocabulary for settings: the CLI, the API and the core agree on every field's name,
default and bounds. Each setting is declared once in the core (``backseat.fields.setting``);
this fails when an edge restates one and drifts (as ``backseat train`` once did: loss scalar,
lr 1e-5, batch 100, epochs 5 against the job form's corrected, the network's lr, 32, 30).

The API side is read from the committed OpenAPI (the frontend's types; the drift test keeps
it equal to the app) and from the routes' own functions; the CLI side from the click
commands typer builds."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest
import typer

from backseat import fields, losses
from backseat.eval_spec import EvalSettings
from backseat.feedback import FeedbackParams
from backseat.formats.options import ImportOptions
from backseat.train import JOB_FIELDS, TrainConfig
from tests.conftest import ROOT

INT64_MAX = 2**63 - 1


def _schemas() -> dict[str, Any]:
    doc = json.loads((ROOT / "frontend/src/api/openapi.json").read_text())
    return doc["components"]["schemas"]


def _flat(prop: dict[str, Any]) -> dict[str, Any]:
    """A property's schema with an optional's non-null branch merged in."""
    out = dict(prop)
    for branch in prop.get("anyOf", []):
        if branch.get("type") != "null":
            out = {**branch, **{k: v for k, v in out.items() if k != "anyOf"}}
    return out


def _expected_api_bounds(f: fields.SettingField) -> dict[str, float]:
    s = f.setting
    if f.base_type is int:  # ints are bounded to int64 in the OpenAPI, as in the database
        lo = s.ge if s.ge is not None else (s.gt + 1 if s.gt is not None else -(2**63))
        return {"minimum": lo, "maximum": s.le if s.le is not None else INT64_MAX}
    keys = (("minimum", s.ge), ("exclusiveMinimum", s.gt), ("maximum", s.le))
    return {k: v for k, v in keys if v is not None}


def _api_bounds(prop: dict[str, Any]) -> dict[str, float]:
    flat = _flat(prop)
    found = {k: flat[k] for k in ("minimum", "exclusiveMinimum", "maximum") if k in flat}
    for branch in prop.get("anyOf", []):  # a union's number member ('max' | degrees > 0)
        found.update({k: branch[k] for k in ("minimum", "exclusiveMinimum", "maximum") if k in branch})
    return found


def _same(a: Any, b: Any) -> bool:
    """Equal, a served float bound (JSON numbers) against the declared int included."""
    if isinstance(a, float) or isinstance(b, float):
        return a is not None and b is not None and math.isclose(a, b)
    return bool(a == b)


def _check_api_model(
    cls: type, model: str, only: tuple[str, ...] | None = None, *, stored: bool = False
) -> None:
    """``stored``: a response model of stored rows, typed without bounds or choices (a row
    written before a bound changed still reads)."""
    props = _schemas()[model]["properties"]
    for f in fields.settings(cls):
        if only is not None and f.name not in only:
            continue
        assert f.name in props, f"{model} has no field {f.name!r} (the core declares it)"
        prop = props[f.name]
        assert prop.get("default") == fields.to_json(f.default), (model, f.name, prop.get("default"))
        assert prop.get("description") == f.setting.help, (model, f.name)
        if stored:
            assert _api_bounds(prop) == {}, (model, f.name)
            continue
        assert _api_bounds(prop) == _expected_api_bounds(f), (model, f.name)
        if f.choices is not None and f.kind == "choice":
            assert set(_flat(prop)["enum"]) == set(f.choices), (model, f.name)


def _cli_options(command: Any) -> dict[str, Any]:
    return {p.name: p for p in command.params if p.param_type_name == "option" and p.name}


def _check_cli(cls: type, options: dict[str, Any], only: tuple[str, ...] | None = None) -> None:
    for f in fields.settings(cls):
        if only is not None and f.name not in only:
            continue
        assert f.name in options, f"the CLI has no option for {f.name!r}"
        opt = options[f.name]
        assert f.cli_name in opt.opts, (f.name, opt.opts)
        default = opt.default
        if f.kind == "list":
            default = [float(v) for v in default] if default is not None else None
        assert default == f.default, (f.name, opt.default, f.default)
        if f.setting.bounds():
            assert fields.bounds_text(f.setting) in (opt.help or ""), (f.name, opt.help)


def test_backseat_train_has_every_trainconfig_setting_with_its_default_and_bounds():
    from backseat.commands.train import FEEDBACK_OPTIONS, train_command

    options = _cli_options(train_command())
    _check_cli(TrainConfig, options)
    _check_cli(FeedbackParams, options, FEEDBACK_OPTIONS)
    assert {n for n in options if n in {f.name for f in fields.settings(TrainConfig)}} == set(JOB_FIELDS)


def test_every_loss_hyperparameter_is_a_trainconfig_setting_with_the_loss_declaration():
    by_name = {f.name: f for f in fields.settings(TrainConfig)}
    for name, spec in losses.REGISTRY.items():
        for h in spec.hyperparams:
            f = by_name[h.field]
            assert (f.default, f.setting.ge, f.setting.gt, f.setting.le) == (h.default, h.ge, h.gt, h.le), (
                name
            )
            assert f.setting.help == h.help, name


def test_the_api_models_are_the_core_declarations():
    _check_api_model(TrainConfig, "TrainJobConfig", JOB_FIELDS)
    _check_api_model(TrainConfig, "TrainJobRecord", JOB_FIELDS, stored=True)
    _check_api_model(FeedbackParams, "FeedbackParams")
    _check_api_model(FeedbackParams, "FeedbackParamsPublic", stored=True)
    _check_api_model(EvalSettings, "EvalSpec")
    _check_api_model(EvalSettings, "EvalJobRecord", stored=True)
    props = _schemas()["DriveImportForm"]["properties"]
    for f in fields.settings(ImportOptions):  # plain bounds (not int64-bounded): as declared
        assert props[f.name].get("default") == f.default, f.name
        want = {
            k: v
            for k, v in (
                ("minimum", f.setting.ge),
                ("exclusiveMinimum", f.setting.gt),
                ("maximum", f.setting.le),
            )
            if v is not None
        }
        assert _api_bounds(props[f.name]) == want, f.name


def test_the_training_options_json_is_the_core_declarations():
    pytest.importorskip("fastapi")
    from backend.api.routes.training_options import training_options

    served = {f.name: f for f in training_options(None).fields}  # type: ignore[arg-type]
    assert list(served) == list(JOB_FIELDS)
    for f in fields.settings(TrainConfig):
        got = served[f.name]
        s = f.setting
        assert (got.default, got.minimum, got.exclusive_minimum, got.maximum) == (
            fields.to_json(f.default),
            s.ge,
            s.gt,
            s.le,
        ), f.name
        assert (got.description, got.group, got.optional) == (s.help, s.group, f.optional), f.name
    hyper = {h for loss in training_options(None).losses for h in loss.hyperparams}  # type: ignore[arg-type]
    assert hyper <= set(served)


def test_the_import_options_served_and_on_the_cli_are_the_core_declarations():
    pytest.importorskip("fastapi")
    from backend.cli.drives import app as drives_app
    from backend.importers.registry import served

    by_name = {o.name: o for o in served().options}
    cmd = typer.main.get_command(drives_app)
    cli = {p.name: p for p in cmd.commands["import"].params if p.param_type_name == "option"}  # type: ignore[attr-defined]
    for f in fields.settings(ImportOptions):
        o = by_name[f.name]
        got = (o.default, o.minimum, o.exclusive_minimum, o.maximum, o.kind)
        want = (f.default, f.setting.ge, f.setting.gt, f.setting.le, f.kind)
        assert all(_same(a, b) for a, b in zip(got, want, strict=True)), (f.name, got, want)
        assert cli[f.name].default == f.default, f.name


def test_a_preset_fills_what_the_command_line_leaves_out_and_bounds_are_refused():
    from backseat.commands.train import _train_config, train_command
    from backseat.presets import PRESETS

    train = train_command()

    def config(*args: str) -> TrainConfig:
        ctx = train.make_context("train", ["--drives", "x", *args])
        return _train_config(ctx, ctx.params)  # type: ignore[no-any-return]

    bc = config("--preset", "bc", "--alpha", "0.5")
    assert (bc.loss, bc.threshold, bc.alpha) == (PRESETS["bc"].train["loss"], True, 0.5)
    assert config().learning_rate == TrainConfig().learning_rate  # the network's, resolved once
    with pytest.raises(typer.BadParameter, match="out of range"):
        config("--alpha", "2")
