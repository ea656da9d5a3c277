"""The subcommands that read a store: ``list``, ``inspect``, ``verify`` and ``plot`` (the text
and figures they print and write, over the public :mod:`catalogs` functions)."""

from __future__ import annotations

import argparse

from workers import InputError

__all__ = ["register", "PLOT_KINDS"]

PLOT_KINDS = ("regime-map", "lle-map", "period-map", "separation-map", "bifurcation",
              "hysteresis", "jumps")


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (list, tuple)):
        return ", ".join(_fmt(v) for v in value)
    return str(value)


def _table(rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)).rstrip()]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
              for r in rows]
    return "\n".join(lines)


def _pick_sweep(store: str, name: str | None) -> str:
    """``name``, or the only sweep of the store when none is given."""
    from catalogs import list_sweeps

    if name is not None:
        return name
    names = [r["name"] for r in list_sweeps(store)]
    if len(names) == 1:
        return names[0]
    if not names:
        raise InputError(f"store {store!r} holds no sweeps yet; run `gearatlas submit SPEC.toml`")
    raise InputError(f"store {store!r} holds several sweeps ({', '.join(names)}); choose one "
                     "with --sweep NAME")


def _cmd_list(args: argparse.Namespace) -> int:
    from catalogs import list_sweeps  # zarr only: starts at once

    rows = list_sweeps(args.store)
    if not rows:
        print(f"{args.store}: no sweeps yet (run `gearatlas submit SPEC.toml`)")
        return 0
    table = []
    damaged = False
    for r in rows:
        shape = " x ".join(str(n) for n in r["shape"]) if r["shape"] else "?"
        done = (f"{r['chunks_done']}/{r['chunks_total']}" if r["chunks_total"] is not None
                else "?")
        pct = f"{100 * r['completion']:.0f}%" if r["completion"] is not None else "?"
        if not str(r["note"]).startswith(("complete", "incomplete")) and "missing" not in \
                str(r["note"]):
            damaged = True
        table.append([r["name"], str(r["model"]), " x ".join(r["axes"]), shape, done, pct,
                      str(r["created"]), r["note"]])
    print(_table(table, ["sweep", "model", "axes", "shape", "chunks", "done", "created (UTC)",
                         "note"]))
    if damaged:
        print(f"some sweeps cannot be read: `gearatlas verify {args.store}` lists the damage")
    return 0


def _cmd_inspect(args: argparse.Namespace) -> int:
    from catalogs import sweep_summary

    name = _pick_sweep(args.store, args.sweep)
    try:
        s = sweep_summary(args.store, name)
    except InputError:
        raise
    except Exception as exc:  # damage the summary cannot read around (a coordinate, metadata)
        from catalogs import REPAIR_HINT

        print(f"sweep {name!r} in {args.store} cannot be read: {type(exc).__name__}: "
              f"{' '.join(str(exc).split())[:160]}")
        print(f"repair: {REPAIR_HINT.format(store=args.store)}")
        return 1
    axes = _table([[a["name"], str(a["size"]), _fmt(a["min"]), _fmt(a["max"]),
                    str(a["spacing"]), str(a["units"])] for a in s["axes"]],
                  ["name", "size", "min", "max", "spacing", "units"])
    out = [f"sweep {s['name']!r} in {args.store} (model {s['model']}, created {s['created']}, "
           f"gearatlas {s['gearatlas_version']}, schema {s['schema_version']})",
           "", "axes:", "  " + axes.replace("\n", "\n  ")]
    missing = s["chunks_missing"]
    plural = "s" if missing > 1 else ""
    state = "complete" if missing == 0 else (f"{missing} chunk{plural} missing: rerun "
                                             "`gearatlas submit` on its spec to finish it")
    out += ["", f"completion: {s['chunks_done']} of {s['chunks_total']} chunks of "
            f"{' x '.join(str(c) for c in s['chunk_shape'])} points ({state})"]
    if s["damaged"]:
        from catalogs import REPAIR_HINT

        out += ["", f"DAMAGED: {len(s['damaged'])} chunks cannot be read (their points count as "
                "not computed below):"]
        out += [f"  {d}" for d in s["damaged"]]
        out += [f"  repair: {REPAIR_HINT.format(store=args.store)}"]
    total = s["points_total"]
    out += ["", "regimes:"]
    out += [f"  {k:<16}{v:>8}  {100 * v / total:5.1f}%" for k, v in s["regime_counts"].items()]
    out += ["", "status:"]
    out += [f"  {k:<16}{v:>8}  {100 * v / total:5.1f}%" for k, v in s["status_counts"].items()]
    computed = total - s["status_counts"].get("not_computed", 0)
    not_ok = computed - s["status_counts"].get("ok", 0)
    if computed:
        out += [f"  labels not ok: {not_ok} of {computed} computed points "
                f"({100 * not_ok / computed:.1f}%): a longer run may change them"]
    out += _hysteresis_lines(args.store, name) if s["continuation"] else []
    out += ["", "continuation: " + (f"yes, along {s.get('continuation_axis') or 'mesh_frequency'}"
                                    if s["continuation"] else "no"),
            "", "fixed parameters:"]
    out += [f"  {k} = {_fmt(v)}" for k, v in s["params"].items()]
    out += ["", "integration:"] + [f"  {k} = {_fmt(v)}" for k, v in s["integration"].items()]
    out += ["", "thresholds:"] + [f"  {k} = {_fmt(v)}" for k, v in s["thresholds"].items()]
    out += ["", f"spec fingerprint: {s['fingerprint']}"]
    print("\n".join(out))
    # a sweep whose coordinates cannot be read is not readable as a whole (open_sweep fails):
    # exit 1; damaged data chunks are listed above and leave the rest readable (exit 0)
    return 1 if any("coordinate cannot be read" in d for d in s["damaged"]) else 0


def _cmd_verify(args: argparse.Namespace) -> int:
    from catalogs import REPAIR_HINT, verify_store

    reports = verify_store(args.store, args.sweep)  # reading: any zarr store or URL
    if args.sweep is None and not reports:
        print(f"{args.store}: no sweeps")
        return 0
    bad = 0
    for r in reports:
        if r.ok:
            print(f"{r.sweep}: ok ({r.chunks_done}/{r.chunks_total} chunks done, {r.chunks_read} "
                  f"stored chunks read back{', crc32c checked' if r.checksummed else ''})")
            continue
        bad += 1
        chunks = r.chunks_to_recompute
        print(f"{r.sweep}: DAMAGED: {len(r.damaged)} problems in {len(chunks)} chunks "
              f"({r.chunks_done}/{r.chunks_total} chunks done, {r.chunks_read} stored chunks "
              "read back)")
        for line in r.lines():
            print(f"  {line}")
    for r in reports:
        if r.leftovers:
            print(f"{r.sweep}: {len(r.leftovers)} leftover *.partial files of interrupted writes "
                  "(harmless; `gearatlas submit` removes them)")
    if bad:
        print(f"repair: {REPAIR_HINT.format(store=args.store)}")
    return 1 if bad else 0


def _hysteresis_lines(store, name) -> list[str]:
    """inspect's lines on a continuation sweep's jumps and coexistence (read lazily)."""
    import numpy as np

    from catalogs import coexistence, continued_axis, jump_counts, open_sweep

    ds = open_sweep(store, name)
    axis = continued_axis(ds)
    counts = jump_counts(ds)
    out = ["", f"jumps along {axis} (threshold {counts.attrs['jump_threshold']:g}; "
               "`gearatlas plot jumps`):"]
    dirs = counts["direction"].values.tolist() if "direction" in counts.dims else \
        [str(ds.attrs.get("direction", "up"))]
    for d in dirs:
        c = counts.sel(direction=d) if "direction" in counts.dims else counts
        values = np.asarray(c.values)
        out.append(f"  {d} sweep: {int(values.sum())} jumps, {int((values > 0).sum())} of "
                   f"{values.size} rows with a jump")
    if "direction" in ds.dims:
        flag = coexistence(ds)
        n = int(flag.sum())
        out.append(f"coexisting attractors (up and down differ): {n} points "
                   "(`gearatlas plot hysteresis`)")
    return out


def _cmd_plot(args: argparse.Namespace) -> int:
    import catalogs

    if args.at and args.kind != "bifurcation":
        raise InputError(f"--at {args.at!r} applies only to 'plot bifurcation' (the values of "
                         f"the held axis); drop it for {args.kind!r}")
    name = _pick_sweep(args.store, args.sweep)
    ds = catalogs.open_sweep(args.store, name)
    path = args.output or f"{name}-{args.kind}.png"
    draw = {
        "regime-map": catalogs.plot_regime_map,
        "lle-map": catalogs.plot_lle_map,
        "period-map": catalogs.plot_period_map,
        "separation-map": catalogs.plot_separation_map,
    }
    if args.kind in ("hysteresis", "jumps"):
        {"hysteresis": catalogs.plot_hysteresis, "jumps": catalogs.plot_jumps}[args.kind](ds, path)
    else:
        # a sweep run both ways draws one direction (--direction, default up)
        ds = catalogs.select_direction(ds, args.direction)
        if args.kind == "bifurcation":
            catalogs.plot_bifurcation(ds, at=args.at or None, path=path)
        else:
            draw[args.kind](ds, path)
    print(f"figure written to {path}")
    return 0


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def register(subparsers) -> None:
    """Add ``list``, ``inspect`` and ``plot`` to the ``gearatlas`` parser."""
    p = subparsers.add_parser("list", help="the sweeps of a store: axes, size, completion",
                              description="List the sweeps of a gearatlas zarr store.")
    p.add_argument("store", metavar="STORE", help="the zarr store directory")
    p.set_defaults(func=_cmd_list)

    p = subparsers.add_parser("inspect", help="one sweep: axes, completion, regime counts, "
                              "parameters", description="Summarise one sweep of a store.")
    p.add_argument("store", metavar="STORE", help="the zarr store directory")
    p.add_argument("--sweep", metavar="NAME", help="the sweep (optional if the store has one)")
    p.set_defaults(func=_cmd_inspect)

    p = subparsers.add_parser(
        "verify", help="read back every stored chunk; report damaged ones (exit 1 if any)",
        description="Read every stored chunk of every variable of the sweeps of a store "
        "(decompressing it and checking its crc32c checksum) and report the damaged ones: "
        "undecodable or truncated chunks, and chunks marked done whose data are missing or "
        "incomplete, with the grid ranges they cover. Exit status 0 when clean, 1 when any is "
        "damaged. `gearatlas submit` of the sweep's spec recomputes the damaged chunks.")
    p.add_argument("store", metavar="STORE", help="the zarr store directory")
    p.add_argument("--sweep", metavar="NAME", help="only this sweep")
    p.set_defaults(func=_cmd_verify)

    p = subparsers.add_parser("plot", help="draw a regime/LLE/period/separation map or a "
                              "bifurcation diagram of a sweep",
                              description="Draw one figure of a sweep to PNG, SVG or PDF.")
    p.add_argument("kind", choices=PLOT_KINDS, help="what to draw")
    p.add_argument("store", metavar="STORE", help="the zarr store directory")
    p.add_argument("--sweep", metavar="NAME", help="the sweep (optional if the store has one)")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="output file, .png, .svg or .pdf (default NAME-KIND.png)")
    p.add_argument("--at", type=_float, nargs="+", action="extend", metavar="VALUE",
                   help="bifurcation: values of the held (non-frequency) axis, one panel each "
                   "(nearest grid line; default first, middle and last)")
    p.add_argument("--direction", choices=("up", "down"), default="up",
                   help="which sweep of a direction = 'both' sweep the maps and bifurcation "
                   "diagrams draw (default up)")
    p.set_defaults(func=_cmd_plot)
