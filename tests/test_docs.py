"""The pages in docs/ against the code and the behaviour they describe.

Two kinds of check: the generated tables must equal what ``docs/generate.py`` makes from the code
now (else: run it), and what the pages say must hold for real objects: documented rules reject
what they say, the example spec parses, a real store holds exactly the documented variables,
dimensions and attributes.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import xarray as xr
import zarr

import catalogs
import workers
from pipeline import parse_spec
from pipeline.spec import AXIS_KEYS, SWEEP_KEYS
from workers import InputError

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"


def _generator():
    spec = importlib.util.spec_from_file_location("docs_generate", DOCS / "generate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _page(name: str) -> str:
    return (DOCS / name).read_text(encoding="utf-8")


def _table_rows(text: str, first_header: str) -> dict[str, list[str]]:
    """Rows of the markdown table whose header starts with ``| first_header |``, by first cell
    (backticks stripped)."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_header} |"))
    rows = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        rows[cells[0].strip("`")] = cells
    return rows


@pytest.mark.parametrize("page", ["model.md", "spec.md", "schema.md"])
def test_generated_tables_match_the_code(page):
    gen = _generator()
    text = _page(page)
    assert gen.render(page, text) == text, (
        f"docs/{page} is stale (the code changed): run python docs/generate.py")


def test_generate_check_command(tmp_path):
    """`python docs/generate.py --check` is the documented command; it passes on fresh pages."""
    done = subprocess.run([sys.executable, str(DOCS / "generate.py"), "--check"],
                          capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr


def test_check_names_a_stale_page(tmp_path, monkeypatch):
    gen = _generator()
    for page in gen.PAGES:
        (tmp_path / page).write_text(_page(page), encoding="utf-8")
    stale = (tmp_path / "spec.md").read_text().replace("| `lle` |", "| `lle_gone` |")
    (tmp_path / "spec.md").write_text(stale)
    monkeypatch.setattr(gen, "DOCS", tmp_path)
    assert gen.stale_pages() == ["docs/spec.md"]


# --------------------------------------------------------------------------- model.md
def test_every_parameter_documented_with_its_default_and_unit():
    rows = _table_rows(_page("model.md"), "parameter")
    assert set(rows) == set(workers.PARAMETERS)
    for model in workers.MODELS:
        for name, value in workers.default_parameters(model).items():
            cells = rows[name]
            shown = cells[3].strip("`")
            if isinstance(value, str):
                assert shown == repr(value), name
            else:  # the cell is a TOML value: parse it as a spec would
                assert tomllib.loads(f"x = {shown}")["x"] == (list(value) if isinstance(
                    value, tuple) else value), name
            assert model in cells[1], name


def _bad_value(rule: str, info):
    """A value that the documented rule excludes (None: the rule excludes nothing simple)."""
    if rule.startswith("> 0"):
        return 0.0
    if rule.startswith(">= 0"):
        return -1e-3
    if rule.startswith(">= 1"):
        return 0.5
    if rule.startswith("integer >= 8"):
        return 7
    if rule.startswith("integer >= 1"):
        return 0
    if rule.startswith("in ("):
        return float(re.match(r"in \(([-\d.e+]+),", rule).group(1))
    if rule.startswith("one of"):
        return "no-such-form"
    if "sum of absolute values < 1" in rule:
        return (0.6, -0.5)
    return None


def test_documented_rules_are_enforced():
    """Each documented rule rejects a value just outside it, and accepts the default."""
    rows = _table_rows(_page("model.md"), "parameter")
    checked = 0
    for name, cells in rows.items():
        info = workers.PARAMETERS[name]
        model = info.models[0]
        bad = _bad_value(cells[4], info)
        workers.resolve_parameters(model, {name: info.default})
        if bad is None:
            assert cells[4].endswith("finite"), (name, cells[4])
            with pytest.raises(InputError):
                workers.resolve_parameters(model, {name: float("nan") if info.kind == "float"
                                                   else (float("nan"),)})
        else:
            with pytest.raises(InputError, match=name):
                workers.resolve_parameters(model, {name: bad})
        checked += 1
    assert checked == len(workers.PARAMETERS)


def test_model_page_states_every_state_component():
    text = _page("model.md")
    for model in workers.MODELS:
        assert " ".join(f"`{n}`" for n in workers.state_names(model)) in text


# --------------------------------------------------------------------------- spec.md
def test_spec_example_parses(tmp_path):
    text = _page("spec.md")
    example = re.search(r"```toml\n(.*?)```", text, re.S).group(1)
    spec = parse_spec(example, store=tmp_path / "a.zarr")
    assert spec.axis_names == ("support_stiffness", "mesh_frequency")
    assert spec.chunks == (4, 16) and spec.integration.steps_per_period == 256


def test_every_spec_key_and_setting_documented_and_accepted(tmp_path):
    text = _page("spec.md")
    sweep_rows = _table_rows(text, "key")  # the first key table is [sweep]'s
    assert set(sweep_rows) == set(SWEEP_KEYS)
    for key in AXIS_KEYS:
        assert f"| `{key}` |" in text
    documented = set(re.findall(r"^\| `(\w+)` \| (?:int|float|bool|str)", text, re.M))
    fields = {f.name: f for cls in (workers.Integration, workers.Thresholds)
              for f in dataclasses.fields(cls)}
    assert documented == set(fields), "run python docs/generate.py"
    # every documented setting works in [sweep.integration] with its documented default
    lines = []
    for name, f in fields.items():
        cell = re.search(rf"^\| `{name}` \| [^|]+(?:\\\|[^|]+)* \| `([^`]+)` \|", text, re.M)
        assert cell, name
        default = cell.group(1)
        if default != "None":
            lines.append(f"{name} = {default}")
            assert tomllib.loads(f"x = {default}")["x"] == f.default, name
    toml = ('[sweep]\nname = "d"\nmodel = "sdof"\n[sweep.axes]\nload = [0.1, 0.2]\n'
            'mesh_frequency = [1.0, 2.0]\n[sweep.integration]\n' + "\n".join(lines) + "\n")
    spec = parse_spec(toml, store=tmp_path / "d.zarr")
    assert spec.integration == workers.Integration()
    assert spec.thresholds == workers.Thresholds()
    with pytest.raises(InputError, match="unknown key 'colour'"):
        parse_spec('[sweep]\nname = "d"\ncolour = 1\n', store=tmp_path / "d.zarr")


# --------------------------------------------------------------------------- schema.md
@pytest.fixture(scope="module")
def created(tmp_path_factory):
    """A real (not computed) gear6dof sweep, created as the pipeline creates it: swept both
    ways, so that it has every variable, dimension and attribute the schema can have."""
    store = str(tmp_path_factory.mktemp("docs") / "atlas.zarr")
    catalogs.create_sweep(
        store, "doc", axes={"support_stiffness": [1e8, 1e9], "mesh_frequency": [1.0, 1.5, 2.0]},
        spacing={"support_stiffness": "log", "mesh_frequency": "linear"}, chunks=(1, 3),
        model="gear6dof", params={}, integration=workers.Integration(sample_periods=64),
        thresholds=workers.Thresholds(), continuation=True, spec_text="x", fingerprint="f",
        continuation_axis="mesh_frequency", direction="both")
    return store


def test_schema_documents_every_stored_variable_dim_and_attribute(created):
    text = _page("schema.md")
    raw = xr.open_zarr(created, group="doc")
    variables = _table_rows(text, "variable")
    assert set(variables) == set(raw.data_vars) - {"chunk_done"}
    assert "`chunk_done`" in text
    for name, cells in variables.items():
        assert cells[2] == str(raw[name].dtype), name
        extra = [d for d in raw[name].dims if d not in ("support_stiffness", "mesh_frequency")]
        assert all(d in cells[1] for d in extra), name
    dims = _table_rows(text, "dimension")
    for d in raw.dims:
        if d in ("support_stiffness", "mesh_frequency"):
            continue
        assert d in dims or any(d in k for k in dims), d
    attrs = _table_rows(text, "attribute")  # the variable attributes table comes first
    ds = catalogs.open_sweep(created, "doc")
    for v in ds.data_vars.values():
        assert set(v.attrs) <= set(attrs), v.name
    documented = re.findall(r"^\| `([\w<>]+)` \|", text.split("## Sweep attributes")[1], re.M)
    patterns = [re.compile("^" + re.escape(d).replace("<name>", r"\w+") + "$")
                for d in documented]
    for key in zarr.open_group(created, path="doc", mode="r").attrs:
        assert any(p.match(key) for p in patterns), key
    for d in documented:
        assert any(re.match("^" + re.escape(d).replace("<name>", r"\w+") + "$", k)
                   for k in ds.attrs), d


def test_schema_flag_tables_decode_like_catalogs(created):
    text = _page("schema.md")
    ds = catalogs.open_sweep(created, "doc")
    for var, head in (("regime", "### Regime codes"), ("status", "### Status codes")):
        section = text.split(head)[1]
        rows = _table_rows(section, "code")
        values = [int(v) for v in ds[var].attrs["flag_values"]]
        meanings = ds[var].attrs["flag_meanings"].split()
        for v, m in zip(values, meanings, strict=True):
            assert rows[str(v)][1] == f"`{m}`"
        assert "not_computed" in rows["-1"][1]


def test_one_row_per_point_recipe(created):
    ds = catalogs.open_sweep(created, "doc")
    frame = ds.drop_dims(["poincare", "line", "state"]).to_dataframe()
    assert len(frame) == 2 * 3 * 2  # a point per direction of the two-way sweep
    assert len(ds.sel(direction="up").drop_dims(["poincare", "line", "state"])
               .to_dataframe()) == 2 * 3


# --------------------------------------------------------------------------- the repository
def test_readme_links_exist_and_nothing_points_outside_the_repo():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for target in ("docs/model.md", "docs/spec.md", "docs/schema.md", "LICENSE"):
        assert f"({target})" in readme
        assert (ROOT / target).is_file()
    assert "BSD 3-Clause" in (ROOT / "LICENSE").read_text()
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    # spelled in pieces so that this file does not name them itself
    outside_names = ("../" + "shared", "/work/" + "shared", "MODEL" + ".md")
    for rel in files:
        path = ROOT / rel
        if path.suffix not in (".py", ".md", ".toml", ".yml", ".txt", "") or not path.is_file():
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        for outside in outside_names:
            assert outside not in text, (rel, outside)
