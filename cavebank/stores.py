"""How every Zarr store of cavebank is opened and finished.

A stage reads and writes a store through its own files (``zarr.json`` of each group and
array), never through a consolidated copy, which would lag behind a store that tasks are
still writing. A group that one task owns is finished by that task's last write
(:func:`finish`): the metadata of every array below it is consolidated into its
``zarr.json``, together with its completion mark, so that a plain
``xarray.open_zarr(URL_OF_THE_GROUP)`` opens it in one read and without a warning. The
bank is one such group, consolidated when its last chunk is done; the events store and
the archive's readings are finished day by day and batch by batch, never at their
roots, whose consolidated copy would grow with every day (16 MB of JSON for two years,
4.9 s to open one day through it).

Zarr-python writes consolidated metadata for Zarr v3 as an extension of its own (not in
the v3 specification): other Zarr implementations read the stores through their files,
as cavebank itself does.
"""

from __future__ import annotations

import warnings

import zarr


def open_group(url: str, mode: str, storage_options: dict | None = None) -> zarr.Group:
    """The Zarr v3 group at ``url`` as its files say (consolidated metadata ignored).

    Parameters
    ----------
    url : str
        Path or fsspec URL.
    mode : str
        ``r``, ``r+``, ``a`` or ``w`` as in :func:`zarr.open_group`.
    """
    return zarr.open_group(url, mode=mode, zarr_format=3, use_consolidated=False,
                           storage_options=storage_options)


def consolidate(url: str, storage_options: dict | None = None) -> None:
    """Write the consolidated metadata of the group at ``url`` (everything below it) into
    its ``zarr.json``."""
    root = open_group(url, "r+", storage_options)
    with warnings.catch_warnings():
        # zarr's notice that v3 consolidation is its own extension (see the module)
        warnings.filterwarnings("ignore", message="Consolidated metadata is currently not",
                                category=UserWarning)
        zarr.consolidate_metadata(root.store, path=root.path, zarr_format=3)


def finish(url: str, attrs: dict, storage_options: dict | None = None) -> None:
    """The last write of a group that one task owns: its metadata consolidated, then
    ``attrs`` (its completion mark) written into the same ``zarr.json``, which keeps the
    consolidated copy. A task killed before has not marked the group complete, so a
    rerun redoes it whole."""
    consolidate(url, storage_options)
    group = zarr.open_group(url, mode="r+", zarr_format=3, use_consolidated=True,
                            storage_options=storage_options)
    group.attrs.update(attrs)
