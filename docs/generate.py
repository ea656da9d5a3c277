"""Regenerate the tables of the pages in docs/ from the code that defines them.

    python docs/generate.py          # rewrite the generated blocks of docs/*.md
    python docs/generate.py --check  # exit 1, naming the stale pages, if any block is out of date

Each page is prose written by hand plus blocks between ``<!-- BEGIN GENERATED name -->`` and
``<!-- END GENERATED name -->`` markers. Only the blocks are rewritten, from:

- ``workers.PARAMETERS`` (model parameters), ``workers.state_names`` (state components), the
  window rule in ``workers._windows``'s docstring and the decision rule in
  ``workers.classify``'s docstring (docs/model.md);
- ``pipeline.spec.SWEEP_KEYS`` / ``AXIS_KEYS`` and the fields and docstrings of
  ``workers.Integration`` and ``workers.Thresholds`` (docs/spec.md);
- ``catalogs._schema`` (variables, dimensions, flags, sweep attributes) (docs/schema.md).

``tests/test_docs.py`` fails, asking to run this script, when a page is stale (e.g. after a new
Integration field or status code).
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import catalogs._schema as S  # noqa: E402
import workers  # noqa: E402
from pipeline import spec as spec_module  # noqa: E402

BEGIN = "<!-- BEGIN GENERATED {} (python docs/generate.py) -->"
END = "<!-- END GENERATED {} -->"


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _code(text) -> str:
    return f"`{text}`"


# --------------------------------------------------------------------------- docs/model.md
def parameter_rule(info: workers.ParameterInfo) -> str:
    """The validation rule of a parameter in words (what ``workers.resolve_parameters`` checks)."""
    rules = {
        "positive": "> 0",
        "nonnegative": ">= 0",
        "finite": "finite",
        "positive_int": "integer >= 1",
        "teeth": "integer >= 8; with the other gear parameters, contact ratio in (1, 2)",
        "ratio": ">= 1",
        "stiffness_harmonics": "finite; sum of absolute values < 1",
    }
    if info.rule == "interval":
        lo, hi = info.bounds
        return f"in ({lo:g}, {hi:g})"
    if info.rule == "choice":
        return "one of " + ", ".join(f"'{c}'" for c in info.choices)
    if info.rule not in rules:
        raise ValueError(f"parameter {info.name!r} has rule {info.rule!r}, which docs/generate.py "
                         "cannot describe yet: add it to parameter_rule")
    text = rules[info.rule]
    if info.kind == "floats":
        text = "list of numbers, each " + text if info.rule == "finite" else "list: " + text
    return text


def _default(value) -> str:
    """A default as a TOML value (floats short when exact, e.g. 3e+08, 0.05)."""
    if isinstance(value, tuple):
        return "[" + ", ".join(_default(v) for v in value) + "]"
    if isinstance(value, float):
        text = f"{value:g}" if float(f"{value:g}") == value else repr(value)
        return text if any(c in text for c in ".e") else text + ".0"
    return repr(value)


def parameters_table() -> str:
    rows = []
    for name, info in workers.PARAMETERS.items():
        rows.append([_code(name), ", ".join(info.models), info.unit or "-",
                     _code(_default(info.default)), parameter_rule(info), info.description])
    return _table(["parameter", "models", "unit", "default", "rule", "meaning"], rows)


def state_table() -> str:
    rows = [[_code(model), workers.state_size(model),
             " ".join(_code(n) for n in workers.state_names(model))] for model in workers.MODELS]
    return _table(["model", "states", "components, in state order"], rows)


def classifier_rule() -> str:
    doc = inspect.getdoc(workers.classify)
    m = re.search(r"Decision rule.*?:\n\n(.*?)\n\n(Returns|Parameters)\n", doc, re.S)
    if m:
        return m.group(1).strip()
    return re.split(r"\n\n(?:Returns|Parameters)\n", doc)[0].strip()  # the whole description


def windows_rule() -> str:
    """How a point is integrated until its label converges: ``workers._windows``'s docstring."""
    import workers._windows as windows

    doc = inspect.getdoc(windows) or ""
    return doc.split("\n\n", 1)[1].strip() if "\n\n" in doc else doc.strip()


# --------------------------------------------------------------------------- docs/spec.md
def docstring_fields(cls) -> dict[str, str]:
    """``name -> description`` from the numpydoc ``Parameters`` section of ``cls``'s docstring."""
    doc = inspect.getdoc(cls) or ""
    m = re.search(r"Parameters\n-+\n(.*?)(\n\n[A-Z][a-z]+\n-+\n|\Z)", doc, re.S)
    out: dict[str, str] = {}
    if not m:
        return out
    name = None
    for line in m.group(1).splitlines():
        head = re.match(r"^(\w+)\s*:", line)
        if head and not line.startswith(" "):
            name = head.group(1)
            out[name] = ""
        elif name is not None and line.strip():
            out[name] = (out[name] + " " + line.strip()).strip()
    return out


def settings_table(cls) -> str:
    described = docstring_fields(cls)
    rows = []
    for f in dataclasses.fields(cls):
        text = described.get(f.name, "(not described in the docstring of "
                                     f"workers.{cls.__name__})")
        default = f.default if f.default is not dataclasses.MISSING else "required"
        shown = "true" if default is True else "false" if default is False else repr(default)
        rows.append([_code(f.name), str(f.type), _code(shown), text])
    return _table(["key", "type", "default", "meaning and rule"], rows)


def sweep_keys_table() -> str:
    return _table(["key", "default", "meaning and rule"],
                  [[_code(k), d, t] for k, (d, t) in spec_module.SWEEP_KEYS.items()])


def axis_keys_table() -> str:
    return _table(["key", "default", "meaning and rule"],
                  [[_code(k), d, t] for k, (d, t) in spec_module.AXIS_KEYS.items()])


def axis_parameters() -> str:
    rows = []
    for model in workers.MODELS:
        names = [n for n in workers.parameter_names(model)
                 if workers.PARAMETERS[n].kind in ("float", "int")]
        rows.append([_code(model), ", ".join(_code(n) for n in names)])
    return _table(["model", "parameters that can be axes (numeric)"], rows)


# --------------------------------------------------------------------------- docs/schema.md
def variables_table() -> str:
    rows = []
    derived = {n: ("(axis 0, axis 1[, direction])", "continuation sweeps with a direction")
               if n == "jump" else ("(axis 0, axis 1)", "direction = 'both' only")
               for n in S.DERIVED_VARIABLES}
    for name, v in {**S.VARIABLES, **S.DERIVED_VARIABLES}.items():
        dims = "(axis 0, axis 1" + (f", {v.extra_dim})" if v.extra_dim else ")")
        if name in derived:
            dims = f"{derived[name][0]}, {derived[name][1]}"
        elif v.extra_dim is None:
            dims = "(axis 0, axis 1[, direction])"
        else:
            dims = f"(axis 0, axis 1[, direction], {v.extra_dim})"
        fill = "NaN" if v.fill_value != v.fill_value else str(v.fill_value)
        units = v.units if v.units is not None else "none (CF flags)"
        rows.append([_code(name), dims, v.dtype, _code(units) if v.units else units,
                     fill, v.long_name, v.description])
    return _table(["variable", "dims", "dtype", "units", "not computed", "long_name",
                   "description"], rows)


def dimensions_table() -> str:
    sizes = {"poincare": "sample_periods", "line": f"N_LINES = {workers.N_LINES}",
             "state": ", ".join(f"{workers.state_size(m)} ({m})" for m in workers.MODELS)}
    rows = [["the two axis parameters", "axis lengths",
             "float64 axis values; attrs units, long_name, description, spacing"]]
    rows += [[_code(d), sizes[d], f"{long}: {what}"] for d, (long, what) in S.EXTRA_DIMS.items()]
    rows.append([_code(S.DIRECTION_DIM), str(len(S.DIRECTION_VALUES)),
                 "only with direction = 'both', right after the grid dims: "
                 + ", ".join(_code(d) for d in S.DIRECTION_VALUES)
                 + " (strings, assigned by open_sweep; not stored as an array)"])
    rows.append([f"{_code(S.CHUNK_DIMS[0])}, {_code(S.CHUNK_DIMS[1])}", "chunk grid",
                 f"only of the stored {_code(S.DONE_VARIABLE)}; not in open_sweep's Dataset"])
    return _table(["dimension", "size", "coordinate"], rows)


def flags_table(which: str) -> str:
    flags = {"regime": S.REGIME_FLAGS, "status": S.STATUS_FLAGS, "jump": S.JUMP_FLAGS,
             "coexistence": S.COEXISTENCE_FLAGS}[which]
    rows = [[v, _code(m)] for v, m in zip(flags["flag_values"], flags["flag_meanings"].split(),
                                          strict=True)]
    rows.append([S.NOT_COMPUTED, f"{_code(S.NOT_COMPUTED_LABEL)} (fill, not a flag value)"])
    return _table(["code", "meaning"], rows)


def sweep_attributes_table() -> str:
    return _table(["attribute", "meaning"],
                  [[_code(k), t] for k, t in S.SWEEP_ATTRIBUTES.items()])


def variable_attributes_list() -> str:
    keys: dict[str, str] = {}
    for name in {**S.VARIABLES, **S.DERIVED_VARIABLES}:
        for model in workers.MODELS:
            for k in S.variable_attrs(name, model):
                keys.setdefault(k, name)
    meaning = {
        "long_name": "short name of the quantity",
        "description": "its definition: formula, scale, conventions",
        "units": "CF units ('1' = dimensionless); absent on the flag variables",
        "flag_values": "CF flag codes, of the variable's dtype",
        "flag_meanings": "CF flag names, space-separated, in flag_values order",
        "comment": "on the flag variables: how the not-computed fill works",
        "not_computed_value": "on the integer variables: the fill code (-1)",
        "state_components": "on the state variables: the component names, space-separated",
    }
    missing = [k for k in keys if k not in meaning]
    if missing:
        raise ValueError(f"variable attributes {missing!r} are not described in "
                         "docs/generate.py's variable_attributes_list")
    return _table(["attribute", "meaning"], [[_code(k), meaning[k]] for k in keys])


PAGES = {
    "model.md": {"parameters": parameters_table, "state": state_table,
                 "windows": windows_rule, "classifier": classifier_rule},
    "spec.md": {"sweep-keys": sweep_keys_table, "axis-keys": axis_keys_table,
                "axis-parameters": axis_parameters,
                "integration": lambda: settings_table(workers.Integration),
                "thresholds": lambda: settings_table(workers.Thresholds)},
    "schema.md": {"dimensions": dimensions_table, "variables": variables_table,
                  "variable-attributes": variable_attributes_list,
                  "regime-flags": lambda: flags_table("regime"),
                  "status-flags": lambda: flags_table("status"),
                  "jump-flags": lambda: flags_table("jump"),
                  "coexistence-flags": lambda: flags_table("coexistence"),
                  "sweep-attributes": sweep_attributes_table},
}


def render(page: str, text: str) -> str:
    """``text`` (the page) with every generated block of ``page`` rewritten from the code."""
    for name, make in PAGES[page].items():
        begin, end = BEGIN.format(name), END.format(name)
        pattern = re.compile(re.escape(begin) + r"\n.*?" + re.escape(end), re.S)
        if not pattern.search(text):
            raise ValueError(f"docs/{page} has no block {begin!r} ... {end!r}")
        block = f"{begin}\n{make()}\n{end}"
        text = pattern.sub(lambda _m, block=block: block, text)
    return text


def stale_pages() -> list[str]:
    """The pages whose generated blocks differ from what the code gives now."""
    out = []
    for page in PAGES:
        text = (DOCS / page).read_text(encoding="utf-8")
        if render(page, text) != text:
            out.append(f"docs/{page}")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="only check; exit 1 if a page is stale")
    args = parser.parse_args(argv)
    if args.check:
        stale = stale_pages()
        for page in stale:
            print(f"{page} is stale: run python docs/generate.py", file=sys.stderr)
        return 1 if stale else 0
    for page in PAGES:
        path = DOCS / page
        text = path.read_text(encoding="utf-8")
        new = render(page, text)
        if new != text:
            path.write_text(new, encoding="utf-8")
            print(f"rewrote docs/{page}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
