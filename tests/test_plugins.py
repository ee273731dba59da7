"""The one plug-in mechanism (aac_jax/plugins.py): lazy module:Name references checked once,
installed entry points listed without importing them, plug-in modules and files loaded by name."""

import importlib.metadata
import sys
import types

import pytest

from aac_jax import plugins
from aac_jax.errors import BadInput


def _registry(checked: list):
    def check(name, obj, options):
        checked.append(name)
        if obj == "bad":
            raise BadInput(f"{name} breaks the protocol")
        return ("checked", obj, options)

    return plugins.Registry("widget", "aac_jax.test_widgets", check)


def test_a_reference_is_imported_and_checked_once_on_first_use(monkeypatch):
    module = types.ModuleType("widget_module")
    module.Thing = "a thing"
    monkeypatch.setitem(sys.modules, "widget_module", module)
    monkeypatch.setattr(plugins, "_entry_points", lambda group: [])
    checked = []
    registry = _registry(checked)
    registry.register("thing", "widget_module:Thing", colour="red")
    assert checked == []  # nothing imported or checked yet
    assert registry.get("thing") == ("checked", "a thing", {"colour": "red"})
    assert registry.get("thing") == ("checked", "a thing", {"colour": "red"}) and checked == ["thing"]
    registry.register("thing", "widget_module:Thing", colour="red")  # the same again: nothing changes
    with pytest.raises(BadInput, match="widget 'thing' is already registered .*replace=True"):
        registry.register("thing", "widget_module:Other")
    registry.register("now", "an object")  # an object is checked at once
    assert checked == ["thing", "now"]
    with pytest.raises(BadInput, match="now2 breaks the protocol"):
        registry.register("now2", "bad")
    assert "now2" not in registry.names()
    registry.register("missing", "widget_module:Nope")
    with pytest.raises(BadInput, match="module 'widget_module' has no 'Nope'"):
        registry.get("missing")
    with pytest.raises(KeyError):
        registry.get("unknown")


def test_installed_entry_points_are_listed_without_importing_them(monkeypatch):
    points = [
        importlib.metadata.EntryPoint("first", "no_such_module_anywhere:Thing", "aac_jax.test_widgets"),
        importlib.metadata.EntryPoint("second", "json:dumps", "aac_jax.test_widgets"),
    ]
    asked = []
    monkeypatch.setattr(plugins, "_entry_points", lambda group: asked.append(group) or points)
    checked = []
    registry = _registry(checked)
    assert registry.names() == ("first", "second") and asked == ["aac_jax.test_widgets"]
    assert checked == [] and "second" in registry
    import json

    assert registry.get("second") == ("checked", json.dumps, {})
    assert registry.entry("second").origin == "entry point of an installed package"
    with pytest.raises(BadInput, match="cannot import module 'no_such_module_anywhere'"):
        registry.get("first")
    registry.names()
    assert asked == ["aac_jax.test_widgets"]  # listed once per process


def test_plugin_modules_and_files_load_once_and_say_what_fails(tmp_path):
    plugin = tmp_path / "my_plugin.py"
    plugin.write_text("LOADS = globals().get('LOADS', 0) + 1\n")
    (first,) = plugins.load([str(plugin)])
    (again,) = plugins.load([f" {plugin} "])
    assert first is again and first.LOADS == 1
    assert str(plugin) in plugins.loaded()
    broken = tmp_path / "broken.py"
    broken.write_text("def f(:\n")
    with pytest.raises(BadInput, match=r"plug-in .*broken.py' failed to import \(line 1\): SyntaxError"):
        plugins.load([str(broken)])
    with pytest.raises(BadInput, match="plug-in 'no_such_plugin_module': cannot import module"):
        plugins.load(["no_such_plugin_module"])
    with pytest.raises(BadInput, match="no file"):
        plugins.load([str(tmp_path / "absent.py")])
    assert plugins.from_environment({plugins.ENV_VAR: " a.b, ,c "}) == ["a.b", "c"]
    assert plugins.from_environment({}) == []


def test_every_user_file_is_imported_by_the_one_loader(tmp_path):
    """Plug-ins, --import's Gymnasium modules and FILE.py:NAME policies all import through
    plugins.import_module: no other module of the package imports a file by itself, and a file that
    fails says so in one line whichever way it came; --import keeps the file's own module name."""
    import glob
    import os

    from aac_jax.outside import policies, pretrained

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    loaders = [
        os.path.relpath(p, root)
        for p in glob.glob(os.path.join(root, "aac_jax", "**", "*.py"), recursive=True)
        if "spec_from_file_location" in open(p).read()
    ]
    assert loaders == [os.path.join("aac_jax", "plugins.py")]
    raising = tmp_path / "raising_policy.py"
    raising.write_text("raise RuntimeError('boom at import')\n")
    with pytest.raises(BadInput, match="raising_policy.py failed to import: RuntimeError: boom at import"):
        policies.load_function(f"{raising}:act")
    with pytest.raises(BadInput, match="--import .*raising_policy.py failed to import: RuntimeError: boom at import"):
        pretrained.import_modules([str(raising)])
    own = tmp_path / "own_named_module.py"
    own.write_text("VALUE = 3\n")
    pretrained.import_modules([str(own)])
    assert sys.modules["own_named_module"].VALUE == 3
    sys.modules.pop("own_named_module")
