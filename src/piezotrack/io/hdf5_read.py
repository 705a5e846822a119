"""Reading HDF5 files (``.h5``, ``.hdf5``) into a :class:`~piezotrack.io.columns.Table`.

Three layouts:

* datasets at the root, named like CSV columns (``time_s``, ``actual_um``, ...),
  read like an ``.npz`` file;
* top-level groups that each hold one trajectory's datasets: one trajectory per
  group, named by the group; the datasets that are read (time, the known and
  mapped signals) must be in every group, others that only some groups hold are
  left out;
* datasets anywhere, addressed by their paths in the mapping
  (``{"/run1/t": "time_s", "/run1/y": "actual_um"}``): only those are read.

Datasets are vectors: 1-D, or of shape (n, 1) or (1, n). A dataset's ``units``
(or ``unit``) attribute declares its unit, as a name suffix would (``"mm"``,
``"mV"``, ``"ms"``); an attribute that contradicts the options is refused.

Only the datasets that are read are loaded, after their declared shape and type
are charged to the file's memory budget (:mod:`piezotrack.io.budget`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from piezotrack.errors import DataError
from piezotrack.io.arrays_read import Declared, table_from_arrays
from piezotrack.io.budget import Budget
from piezotrack.io.columns import ID_COLUMN, SIGNAL_OF_COLUMN, TIME_COLUMN, Table, listing
from piezotrack.io.layout import ReadOptions
from piezotrack.io.names import needed_source
from piezotrack.io.units import POSITION_UNITS, TIME_UNITS, VOLTAGE_UNITS, kind_of


def _datasets(handle) -> list[str]:
    import h5py

    out: list[str] = []

    def visit(name: str, obj: object) -> None:
        if isinstance(obj, h5py.Dataset):
            out.append("/" + name)

    handle.visititems(visit)
    return out


def read_hdf5(path: Path, options: ReadOptions, required: tuple[str, ...]) -> Table:
    import h5py

    try:
        handle = h5py.File(path, "r")
    except OSError as exc:
        raise DataError(
            f"{path}: cannot be read as an HDF5 file ({exc}); write it with h5py, MATLAB's "
            "h5write or HDFView, or export a CSV"
        ) from None
    with handle:
        paths = [key for key in options.mapping if key.startswith("/")]
        if paths:
            return _by_paths(path, handle, options, required)
        items = list(handle.items())
        datasets = {k: v for k, v in items if isinstance(v, h5py.Dataset)}
        groups = {k: v for k, v in items if isinstance(v, h5py.Group)}
        if datasets:
            table = table_from_arrays(
                path, _declared(datasets), options, required, load=_loader(path, datasets), kind="dataset"
            )
            _declare_units(path, table, datasets, options)
            table.ignored.extend((f"/{g}", "ignored (a group; the root datasets are read)") for g in groups)
            table.layout = "HDF5: datasets at the root"
            return table
        if not groups:
            raise DataError(
                f"{path}: holds no datasets; expected vectors named time_s, reference_um, "
                "actual_um, ... at the root or in one group per trajectory"
            )
        return _by_groups(path, groups, options, required)


def _declared(datasets: dict) -> dict[str, Declared]:
    """Each dataset's shape and dtype, from its header (nothing read)."""
    return {k: Declared(tuple(int(s) for s in v.shape), v.dtype) for k, v in datasets.items()}


def _loader(path: Path, datasets: dict):
    """Reads the named datasets (already charged to the budget)."""

    def load(names):
        out = {}
        for key in names:
            try:
                out[key] = datasets[key][()]
            except (OSError, ValueError, TypeError) as exc:
                raise DataError(f"{path}: dataset {key} cannot be read ({exc}); corrupt file?") from None
        return out

    return load


def _attr_unit(dataset) -> str | None:
    for key in ("units", "unit"):
        if key in dataset.attrs:
            value = dataset.attrs[key]
            if isinstance(value, np.ndarray) and value.size == 1:
                value = value.reshape(-1)[0]
            if isinstance(value, bytes | np.bytes_):
                value = value.decode("utf-8", "replace")
            return str(value).strip()
    return None


def _declare_units(path: Path, table: Table, datasets: dict, options: ReadOptions, where: str = "") -> None:
    """Units from the datasets' ``units`` (or ``unit``) attributes, as a name suffix would.

    An attribute piezotrack cannot read on a time or signal column is refused unless
    the options give that column's unit.
    """
    for col, source in table.sources.items():
        dataset = datasets.get(source)
        unit = None if dataset is None else _attr_unit(dataset)
        if not unit or col == ID_COLUMN:
            continue
        signal = SIGNAL_OF_COLUMN.get(col)
        if col == TIME_COLUMN:
            known, given = unit in TIME_UNITS, options.time_unit
            hint = f"time_unit=UNIT (one of {', '.join(TIME_UNITS)})"
            suggest = {"time_unit": "UNIT"}
        elif signal is not None and kind_of(signal) is not None:
            known = unit in (POSITION_UNITS if kind_of(signal) == "position" else VOLTAGE_UNITS)
            given = options.units.get(signal)
            hint = f"units={{{signal!r}: UNIT}}"
            suggest = {"units": f"{signal}=UNIT"}
        else:
            continue  # a signal without a known unit: its attribute is only information
        if not known:
            if given:
                continue  # the options say what the file's words mean
            raise DataError(
                f"{path}: dataset {source}{where} has units attribute {unit!r}, which "
                f"piezotrack does not know; give the unit with {hint}",
                suggest=suggest,
            )
        suffix = table.declared.get(col)
        if suffix and suffix != unit:
            raise DataError(
                f"{path}: dataset {source}{where} is named for {suffix} but its units "
                f"attribute says {unit!r}; rename it or fix the attribute"
            )
        table.declared[col] = unit


def _by_paths(path: Path, handle, options: ReadOptions, required: tuple[str, ...]) -> Table:
    import h5py

    plain = [key for key in options.mapping if not key.startswith("/")]
    if plain:
        raise DataError(
            f"{path}: the mapping gives dataset paths and plain names "
            f"({', '.join(plain)}); with paths, give every dataset by its path, e.g. "
            "/run1/t=time_s,/run1/y=actual_um"
        )
    raw: dict[str, object] = {}
    for key in options.mapping:
        obj = handle.get(key)
        if obj is None:
            raise DataError(
                f"{path}: dataset {key} (named in the mapping) is not in the file; "
                f"datasets found: {listing(_datasets(handle))}"
            )
        if not isinstance(obj, h5py.Dataset):
            raise DataError(
                f"{path}: {key} (named in the mapping) is a group, not a dataset; "
                f"datasets found: {listing(_datasets(handle))}"
            )
        raw[key] = obj
    table = table_from_arrays(path, _declared(raw), options, required, load=_loader(path, raw), kind="dataset")
    _declare_units(path, table, raw, options)
    table.layout = "HDF5: datasets by path (mapping)"
    return table


def _by_groups(path: Path, groups: dict, options: ReadOptions, required: tuple[str, ...]):
    import h5py

    tables: list[Table] = []
    names: list[str] = []
    contents: dict[str, dict] = {}
    for name, group in groups.items():
        inner = {k: v for k, v in group.items() if isinstance(v, h5py.Dataset)}
        if not inner:
            raise DataError(
                f"{path}: group /{name} holds no datasets; with one group per trajectory "
                "each group holds that trajectory's vectors (time_s, actual_um, ...); or "
                "address datasets by path in the mapping, e.g. "
                "mapping={'/group/t': 'time_s', ...}",
                suggest={"mapping": "/group/t=time_s,..."},
            )
        contents[name] = inner
    # The datasets read (time, known, mapped and required signals) must be in every group;
    # others that only some groups hold are left out of all.
    every = set.intersection(*(set(inner) for inner in contents.values()))
    partial: dict[str, list[str]] = {}
    for name, inner in contents.items():
        for key in inner:
            if key not in every:
                partial.setdefault(key, []).append(name)
    left_out = []
    for key, holders in partial.items():
        if needed_source(key, options, required):
            lacking = next(g for g in contents if key not in contents[g])
            only = sorted(set(contents[lacking]) - set(contents[holders[0]]))
            raise DataError(
                f"{path}: group /{lacking} has no dataset {key}, which group /{holders[0]} has and "
                f"which is read (as {options.mapping.get(key, key)}; only in /{lacking}: {listing(only)}); "
                f"every trajectory group needs the same datasets for the columns read: add it to "
                f"/{lacking}, or leave the group out"
            )
        left_out.append((key, f"ignored (only in {len(holders)} of {len(contents)} groups)"))
    budget = Budget(path)
    for name, inner in contents.items():
        inner = {k: v for k, v in inner.items() if k in every}

        def where(row: int, group_name: str = name) -> str:
            return f"group /{group_name}, data row {row + 1}"

        table = table_from_arrays(
            path,
            _declared(inner),
            options,
            required,
            where=where,
            load=_loader(path, inner),
            budget=budget,
            kind="dataset",
        )
        _declare_units(path, table, inner, options, f" in group /{name}")
        if tables and table.declared != tables[0].declared:
            raise DataError(
                f"{path}: the units attributes of group /{name} ({table.declared}) differ "
                f"from those of group /{names[0]} ({tables[0].declared}); every trajectory "
                "group needs the same units"
            )
        if table.ids is not None:
            raise DataError(
                f"{path}: group /{name} has a {ID_COLUMN} dataset; with one group per "
                "trajectory the group names the trajectory, so leave it out (or ignore it: "
                f"ignore=({ID_COLUMN!r},))",
                suggest={"ignore": ID_COLUMN},
            )
        tables.append(table)
        names.append(name)
    lengths = [next(iter(t.columns.values())).shape[0] for t in tables]
    starts = np.cumsum([0, *lengths])
    common = [col for col in tables[0].columns if all(col in t.columns for t in tables)]
    for col in {c for t in tables for c in t.columns} - set(common):  # a vector of the run's length in some groups only
        left_out.append((tables[0].sources.get(col, col), "ignored (a signal vector in some groups only)"))
    offsets = {t.time_offset for t in tables}
    columns = {
        col: np.concatenate(
            [t.columns[col] + (t.time_offset - min(offsets) if col == TIME_COLUMN else 0.0) for t in tables]
        )
        for col in common
    }
    codes = np.repeat(np.arange(len(tables)), lengths)

    def where_all(row: int) -> str:
        k = int(np.searchsorted(starts, row, side="right")) - 1
        return tables[k].where(row - int(starts[k]))

    first = tables[0]
    return Table(
        columns,
        (codes, names),
        where_all,
        sources={k: v for k, v in first.sources.items() if k in columns},
        declared=first.declared,
        ignored=[*first.ignored, *left_out],
        layout=f"HDF5: one trajectory per group ({len(tables)} groups)",
        notes=first.notes,
        time_offset=min(offsets),
    )
