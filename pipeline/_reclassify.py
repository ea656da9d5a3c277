"""Re-label a stored sweep with new classifier thresholds, from its stored metrics.

Which thresholds can be re-applied exactly (the result equals a fresh run of the spec with the
new thresholds, value for value):

* ``lle_zero_tolerance``, ``lle_sigmas``, ``marginal_sigmas``, ``marginal_wide_error``: they
  decide only the label (and status) of the aperiodic points (stored ``period`` 0, not
  unbounded) from the stored ``lle`` and
  ``lle_error``; the periodic, subharmonic and unbounded labels (and ``unsettled``: a period
  found only at the loose tolerance) do not depend on them. This holds with ``converge = false``;
  with ``converge`` on the label of every window also decides how long a point is integrated
  (a chaotic label waits for ``lle_sample_periods`` and ``chaos_min_periods``), so the stored
  metrics are not those the new thresholds would have produced: refused.
* ``jump_threshold``, ``coexistence_tolerance``: recomputed from the stored ``dte_rms``,
  ``poincare_dte``, ``regime`` and ``period`` in a continuation sweep with a ``direction``;
  elsewhere they have no effect and only the attributes change (as ``shrink_ratio`` with
  ``converge`` off).
* ``period_tolerance``, ``loose_period_tolerance``, ``blowup_bound`` (used by the kernel and
  the period search on Poincare samples that are not all stored) and ``shrink_ratio`` with
  ``converge`` on (it steers the windows): refused, with the command that recomputes.

Order of writes: the group attribute ``reclassify_pending`` (the ``--set`` arguments), then the
new ``regime`` and ``status`` (and ``jump``, ``coexistence``) chunk by chunk (each chunk file
replaced whole, by rename), then the sweep's attributes in one rewrite (thresholds, spec text,
fingerprint, ``reclassify_pending`` removed), then the store's consolidated metadata. If
interrupted, some chunks carry the new labels while the attributes name the old thresholds:
``gearatlas submit`` refuses the sweep until a rerun of ``gearatlas reclassify`` (with any
values) completes it, recomputing every chunk from the stored metrics, which it never changes.
"""

from __future__ import annotations

import dataclasses
from datetime import UTC, datetime
from typing import Any

import numpy as np

from workers import InputError, Thresholds
from workers.settings import HYSTERESIS_ONLY

from ._settings_text import parse_setting

__all__ = ["reclassify", "REAPPLIED", "REFUSED"]

#: Thresholds re-applied from the stored metrics (the LLE ones need ``converge = false``).
LLE_THRESHOLDS = ("lle_zero_tolerance", "lle_sigmas", "marginal_sigmas", "marginal_wide_error")
REAPPLIED = (*LLE_THRESHOLDS, *HYSTERESIS_ONLY, "shrink_ratio")
#: Thresholds that cannot be re-applied from stored data, and why.
REFUSED = {
    "period_tolerance": "the period search runs on Poincare samples of every window, not all "
                        "stored, and steers the adaptive transient",
    "loose_period_tolerance": "the period at the loose tolerance is not stored",
    "blowup_bound": "the kernel stops integrating at it",
}

_UNSETTLED, _NONFINITE, _BOUND, _UNCONVERGED = 1, 3, 4, 6
#: Group attribute present while a reclassify is under way (its --set arguments).
PENDING = "reclassify_pending"


def _inputs(period: np.ndarray, status: np.ndarray) -> tuple[np.ndarray, ...]:
    """The classifier's inputs (tight and loose period, blow-up status) from its stored
    outputs: exact for every status but ``unconverged`` (which needs ``converge`` on)."""
    blown = np.where((status == _NONFINITE) | (status == _BOUND), status, 0).astype(np.int8)
    p = np.where(blown != 0, 0, period).astype(np.int64)
    loose = p.copy()
    tight = np.where(status == _UNSETTLED, 0, p)
    return tight, loose, blown


def _new_thresholds(old: Thresholds, changes: dict[str, Any]) -> Thresholds:
    names = [f.name for f in dataclasses.fields(Thresholds)]
    parsed = {}
    for key, value in changes.items():
        if key not in names:
            raise InputError(f"--set {key}={value}: {key!r} is not a classifier threshold; "
                             f"reclassify takes {', '.join(REAPPLIED)}")
        parsed[key] = parse_setting(Thresholds, key, value)
    return dataclasses.replace(old, **parsed)


def reclassify(store, name: str, changes: dict[str, Any] | None = None, *,
               dry_run: bool = False, **thresholds: Any) -> dict:
    """Re-label sweep ``name`` of ``store`` with new classifier thresholds.

    Parameters
    ----------
    store : path
        The zarr store.
    name : str
        The sweep.
    changes, **thresholds
        New values of :class:`workers.Thresholds` fields (strings are parsed, as ``--set``).
    dry_run : bool
        Only check and count what would change.

    Returns
    -------
    dict
        ``changed`` (threshold -> (old, new)), ``points_relabelled`` (points whose regime or
        status changed), ``chunks`` (chunks rewritten), ``fingerprint`` (the new one),
        ``spec_text`` (the spec with the new thresholds, which then resumes this sweep).

    Raises
    ------
    InputError
        An unknown sweep or threshold, a bad value, or a threshold that cannot be re-applied
        from the stored data (see the module docstring); nothing is written then.
    """
    import zarr

    import catalogs
    from catalogs import _schema as S
    from catalogs import _store

    from .spec import _replace, parse_spec

    changes = {**(changes or {}), **thresholds}
    if not changes:
        raise InputError("nothing to change; give e.g. --set lle_zero_tolerance=0.01")
    path = _store.check_store(store)
    attrs = _store.sweep_group_attrs(path, name)
    _store.check_schema(path, name, attrs)
    with catalogs.sweep_lock(path, name):
        attrs = _store.sweep_group_attrs(path, name)
        spec = parse_spec(attrs.get("spec_text", ""), store=path,
                          source=f"the stored spec of sweep {name!r}")
        if spec.fingerprint != attrs.get("spec_fingerprint"):
            raise InputError(f"sweep {name!r} in {path!r}: its stored spec text does not give "
                             "its stored fingerprint (written by another gearatlas version?); "
                             "rerun its spec with `gearatlas submit SPEC.toml --overwrite`")
        old = spec.thresholds
        new = _new_thresholds(old, changes)
        changed = {k: (getattr(old, k), getattr(new, k)) for k in changes
                   if getattr(old, k) != getattr(new, k)}
        converge = spec.integration.converge
        for key in changed:
            if key in REFUSED or (key == "shrink_ratio" and converge):
                why = REFUSED.get(key, "with converge on it steers how long points run")
                raise InputError(
                    f"{key} cannot be re-applied from the stored data ({why}); recompute with "
                    f"`gearatlas submit SPEC.toml --overwrite` (SPEC.toml with {key} = "
                    f"{getattr(new, key)!r}) or give the sweep a new name")
            if key in LLE_THRESHOLDS and converge:
                raise InputError(
                    f"{key} cannot be re-applied to sweep {name!r}: it has converge = true, "
                    "where each window's label also decides how long a point is integrated, "
                    "so a fresh run would store other metrics; recompute with `gearatlas "
                    f"submit SPEC.toml --overwrite` (SPEC.toml with {key} = "
                    f"{getattr(new, key)!r})")
        new_spec = _replace(spec, thresholds=new, text=None)
        summary = {"changed": changed, "points_relabelled": 0, "chunks": 0,
                   "fingerprint": new_spec.fingerprint, "spec_text": new_spec.text}
        # the LLE thresholds asked for are re-applied even at their stored values, so that a
        # rerun completes an interrupted reclassify whichever values it asks for
        relabel = not converge and any(k in LLE_THRESHOLDS for k in changes)
        hysteresis = spec.direction is not None and (
            relabel or any(k in HYSTERESIS_ONLY for k in changes))
        pending = attrs.get(PENDING)
        if not changed and not ((relabel or hysteresis) and pending):
            return summary
        meta = zarr.open_group(path, path=name, mode="r" if dry_run else "r+",
                               use_consolidated=False)
        if not dry_run:  # before any chunk: a submit refuses the half-relabelled sweep
            meta.attrs.update({PENDING: " ".join(
                f"--set {k}={v!r}" for k, v in new.as_dict().items() if k in changes)})
        group = _Arrays(meta)
        done = catalogs.done_chunks(path, name)
        shape = tuple(group["regime"].shape[:2])
        chunks = tuple(int(c) for c in attrs["chunk_shape"])
        for ij in map(tuple, np.argwhere(done)):
            sl = S.chunk_slices(shape, chunks, ij)
            if relabel:
                summary["points_relabelled"] += _relabel_chunk(group, sl, new, dry_run)
            if hysteresis:
                _hysteresis_chunk(group, sl, spec, new, dry_run)
            summary["chunks"] += 1
        if dry_run:
            return summary
        entry = (datetime.now(UTC).isoformat(timespec="seconds") + ": "
                 + ", ".join(f"{k} {a!r} -> {b!r}" for k, (a, b) in changed.items()))
        final = {k: v for k, v in meta.attrs.asdict().items() if k != PENDING}
        if changed:
            final["reclassified"] = "; ".join(filter(None, [final.get("reclassified", ""),
                                                            entry]))
        final.update({
            **{f"threshold_{k}": v for k, v in new.as_dict().items()},
            "spec_text": new_spec.text,
            "spec_fingerprint": new_spec.fingerprint,
        })
        meta.attrs.put(final)  # one rewrite of the group's zarr.json
    with _store._store_lock(path):
        _store._reconsolidate(path)
    return summary


class _Arrays:
    """The sweep's arrays, opened once, writing every chunk even where it equals the fill
    (as the pipeline's writer does: a chunk marked done has a file for every variable)."""

    def __init__(self, group):
        self._group, self._open = group, {}

    def __getitem__(self, name: str):
        if name not in self._open:
            self._open[name] = self._group[name].with_config({"write_empty_chunks": True})
        return self._open[name]


def _relabel_chunk(group, sl: tuple[slice, slice], thresholds: Thresholds,
                   dry_run: bool) -> int:
    import workers

    period = group["period"][sl]
    status = group["status"][sl]
    regime = group["regime"][sl]
    lle, err = group["lle"][sl], group["lle_error"][sl]
    if np.any(status == _UNCONVERGED):  # only with converge on, refused before
        raise InputError("unconverged points cannot be relabelled; recompute with --overwrite")
    tight, loose, blown = _inputs(period.ravel(), status.ravel())
    r, p, s = workers.classify(tight, loose, lle.ravel(), err.ravel(), blown, thresholds)
    r, s = r.reshape(regime.shape), s.reshape(status.shape)
    computed = regime >= 0
    r, s = np.where(computed, r, regime), np.where(computed, s, status)
    assert np.array_equal(np.where(computed, p.reshape(period.shape), period), period)
    n = int(np.sum((r != regime) | (s != status)))
    if not dry_run:
        group["regime"][sl] = r.astype(regime.dtype)
        group["status"][sl] = s.astype(status.dtype)
    return n


def _hysteresis_chunk(group, sl, spec, thresholds: Thresholds, dry_run: bool) -> None:
    from workers.hysteresis import chunk_flags

    stored = {v: group[v][sl] for v in ("regime", "period", "dte_rms", "poincare_dte")}
    if spec.direction == "both":  # (n0, n1, direction, ...): up then down
        per = {d: {v: a[:, :, k] for v, a in stored.items()}
               for k, d in enumerate(("up", "down"))}
    else:
        per = {spec.direction: stored}
    flags = chunk_flags(per, spec.continue_along, thresholds.jump_threshold,
                        thresholds.coexistence_tolerance)
    if spec.direction == "both":
        jump = np.stack([flags["jump"]["up"], flags["jump"]["down"]], axis=2)
        if not dry_run:
            group["coexistence"][sl] = flags["coexistence"]
    else:
        jump = flags["jump"][spec.direction]
    if not dry_run:
        group["jump"][sl] = jump.astype(group["jump"].dtype)
