"""requirements.lock: the versions `make` installs satisfy pyproject.toml's ranges, every
pin carries its hashes, and this environment is the locked one."""

import re
import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).parents[1]
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==(\S+)")


def locked(text: str) -> dict[str, tuple[Version, int]]:
    """Each pinned package of a lock file's text: its version and how many hashes it has."""
    out: dict[str, tuple[Version, int]] = {}
    name = None
    for line in text.splitlines():
        if m := PIN.match(line):
            name = canonicalize_name(m[1])
            out[name] = (Version(m[2]), 0)
        elif name and line.strip().startswith("--hash=sha256:"):
            out[name] = (out[name][0], out[name][1] + 1)
    return out


def wanted() -> list[Requirement]:
    """pyproject.toml's requirements with the dev extra, for this interpreter."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = [Requirement(r) for r in
            project["dependencies"] + project["optional-dependencies"]["dev"]]
    return [r for r in reqs if r.marker is None or r.marker.evaluate()]


LOCK = locked((ROOT / "requirements.lock").read_text())


@pytest.mark.parametrize("req", wanted(), ids=str)
def test_the_lock_satisfies_each_range_of_pyproject(req):
    name = canonicalize_name(req.name)
    assert name in LOCK, f"requirements.lock has no {req.name}: run `make lock`"
    version, _ = LOCK[name]
    assert req.specifier.contains(version, prereleases=True), (
        f"requirements.lock pins {req.name}=={version}, outside pyproject.toml's "
        f"{req.specifier}: run `make lock`")


def test_every_pin_has_a_hash_and_names_its_version_exactly():
    assert len(LOCK) > 50, "requirements.lock holds too few pins to be the resolved set"
    assert not [n for n, (_, hashes) in LOCK.items() if hashes == 0]


def test_the_parser_reads_what_uv_writes():
    text = ("# comment\nnumpy==2.4.6 \\\n    --hash=sha256:aa \\\n    --hash=sha256:bb\n"
            "    # via cavebank\ntorch==2.13.0+cpu \\\n    --hash=sha256:cc\n")
    assert locked(text) == {"numpy": (Version("2.4.6"), 2),
                            "torch": (Version("2.13.0+cpu"), 1)}


@pytest.mark.parametrize("req", wanted(), ids=str)
def test_this_environment_is_the_locked_one(req):
    """`make`'s set-up installs requirements.lock: what is installed is what is locked."""
    installed = Version(metadata.version(req.name))
    assert installed == LOCK[canonicalize_name(req.name)][0], (
        f"{req.name} {installed} is installed, {LOCK[canonicalize_name(req.name)][0]} is "
        f"locked: rerun the set-up (rm .venv/.installed; make test)")
