"""requirements.lock: it pins every package the project asks for (with every extra make installs),
every make target that installs takes its versions from it, and this environment is what it says."""

import importlib.metadata
import os
import re
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def locked() -> dict:
    pins = {}
    for line in open(os.path.join(ROOT, "requirements.lock"), encoding="utf-8"):
        match = re.match(r"^([A-Za-z0-9][A-Za-z0-9_.\-]*)==([^\s;\\]+)", line)
        if match:
            pins[canonical(match.group(1))] = match.group(2)
    return pins


def requirement_name(spec: str) -> str:
    return canonical(re.match(r"^\s*([A-Za-z0-9][A-Za-z0-9_.\-]*)", spec).group(1))


def test_the_lock_pins_every_requirement_of_every_installed_extra():
    project = tomllib.load(open(os.path.join(ROOT, "pyproject.toml"), "rb"))["project"]
    makefile = open(os.path.join(ROOT, "Makefile"), encoding="utf-8").read()
    extras = re.search(r"^EXTRAS := (.+)$", makefile, re.M).group(1).split(",")
    wanted = list(project["dependencies"]) + [r for e in extras for r in project["optional-dependencies"][e]]
    pins = locked()
    missing = sorted({requirement_name(r) for r in wanted} - set(pins))
    assert not missing, f"not in requirements.lock (run make lock): {missing}"
    assert len(pins) > 100  # the whole tree, not only the direct requirements


def test_every_make_target_that_installs_uses_the_lock():
    makefile = open(os.path.join(ROOT, "Makefile"), encoding="utf-8").read()
    installs = [line.strip() for line in makefile.splitlines() if "pip install" in line and "-e " in line]
    assert installs, "the Makefile installs the package somewhere"
    for line in installs:
        assert "-c $(LOCK)" in line, f"installs without the lock: {line}"
    assert re.search(r"^LOCK := requirements.lock$", makefile, re.M)
    assert re.search(r"^\$\(STAMP\): pyproject.toml \$\(LOCK\)$", makefile, re.M)  # a new lock reinstalls


def test_this_environment_has_the_locked_versions():
    off = []
    for name, version in locked().items():
        try:
            have = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            off.append(f"{name}: locked, not installed")
            continue
        if have != version:
            off.append(f"{name}: {have} installed, {version} locked")
    assert not off, off
