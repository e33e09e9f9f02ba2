"""The package surface: stubs match the runtime, the example runs."""

import ast
import pathlib
import subprocess
import sys

import flatfall
import flatfall._core

ROOT = pathlib.Path(__file__).resolve().parents[2]
STUB = pathlib.Path(flatfall.__file__).with_name("_core.pyi")


def stub_classes():
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    classes = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            members = set()
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    members.add(item.name)
                elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                    members.add(item.target.id)
            classes[node.name] = members
    return classes


def test_stub_and_package_are_shipped():
    assert STUB.is_file()
    assert STUB.with_name("py.typed").is_file()


def test_stub_declares_every_public_runtime_name():
    classes = stub_classes()
    for name in flatfall.__all__:
        obj = getattr(flatfall, name)
        if not isinstance(obj, type):
            continue
        assert name in classes, f"{name} missing from _core.pyi"
        if issubclass(obj, BaseException):
            continue
        public = {m for m in vars(obj) if not m.startswith("_")}
        assert public <= classes[name], f"{name}: {sorted(public - classes[name])} not in stub"
        assert classes[name] - {"__init__", "__eq__", "__reduce__", "__hash__"} <= public


def test_singularity_error_attributes_are_stubbed():
    assert {"set", "value", "tolerance", "index"} <= stub_classes()["SingularityError"]


# Public names implemented in Python (typed inline), by module.
PYTHON_NAMES = {
    "monte_carlo": "flatfall.montecarlo",
    "animate": "flatfall.animate",
    "animate_strip": "flatfall.animate",
    "atlas": "flatfall.atlas",
    "size_rotors": "flatfall.sizing",
}


def test_all_names_come_from_the_native_module():
    for name in flatfall.__all__:
        obj = getattr(flatfall, name)
        if name in PYTHON_NAMES:
            assert obj.__module__ == PYTHON_NAMES[name]
            assert not hasattr(flatfall._core, name)
        else:
            assert obj is getattr(flatfall._core, name)


def test_private_native_helpers_are_stubbed():
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    stubbed = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    runtime = {n for n in vars(flatfall._core) if n.startswith("_") and not n.startswith("__")}
    helpers = {n for n in runtime if callable(getattr(flatfall._core, n))}
    assert helpers <= stubbed, sorted(helpers - stubbed)


def test_paper_example_runs_and_reports_the_sign_condition():
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "paper_example.py")],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    ).stdout
    assert "Table I as printed (+0.001 rad/s): signs of f13_dot = -1, -1 -> violated" in out
    assert "rates reversed (-0.001 rad/s): signs of f13_dot = +1, +1 -> holds" in out
    assert "f11, f12, f13 = 2.111503, 0.000000, 8.751442e-04" in out
