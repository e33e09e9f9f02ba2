"""The package surface: stubs match the runtime, the example runs."""

import ast
import inspect
import pathlib
import subprocess
import sys

import pytest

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
        if not isinstance(obj, type) or name in PYTHON_NAMES:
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
    "MonteCarloResult": "flatfall.montecarlo",
    "MonteCarloSummary": "flatfall.montecarlo",
    "MonteCarloCase": "flatfall.montecarlo",
}


def test_all_names_come_from_the_native_module():
    for name in flatfall.__all__:
        obj = getattr(flatfall, name)
        if name in PYTHON_NAMES:
            assert obj.__module__ == PYTHON_NAMES[name]
            assert not hasattr(flatfall._core, name)
        else:
            assert obj is getattr(flatfall._core, name)


def _stub_parameters(fn: ast.FunctionDef, drop_first: bool) -> list[tuple[str, str, object]]:
    """(name, kind, default) of a stub's parameters, ``inspect.Parameter`` kinds; the default
    is ``inspect.Parameter.empty`` when there is none and ``...`` when the stub leaves it
    unsaid."""
    a = fn.args
    out: list[tuple[str, str, object]] = []
    positional = a.posonlyargs + a.args
    defaults = [inspect.Parameter.empty] * (len(positional) - len(a.defaults)) + [
        ast.literal_eval(d) for d in a.defaults
    ]
    for k, (arg, default) in enumerate(zip(positional, defaults)):
        kind = "POSITIONAL_ONLY" if k < len(a.posonlyargs) else "POSITIONAL_OR_KEYWORD"
        out.append((arg.arg, kind, default))
    if a.vararg is not None:
        out.append((a.vararg.arg, "VAR_POSITIONAL", inspect.Parameter.empty))
    for arg, d in zip(a.kwonlyargs, a.kw_defaults):
        default = inspect.Parameter.empty if d is None else ast.literal_eval(d)
        out.append((arg.arg, "KEYWORD_ONLY", default))
    if a.kwarg is not None:
        out.append((a.kwarg.arg, "VAR_KEYWORD", inspect.Parameter.empty))
    return out[1:] if drop_first else out


def _runtime_parameters(obj: object) -> list[tuple[str, str, object]]:
    sig = inspect.signature(obj)  # for pyo3 objects, from __text_signature__
    return [(p.name, p.kind.name, p.default) for p in sig.parameters.values()]


def _decorators(fn: ast.FunctionDef) -> set[str]:
    return {d.id for d in fn.decorator_list if isinstance(d, ast.Name)}


def stub_signatures():
    """(qualified name, runtime object, stub parameters) of every public function and method
    of the stub (a class's ``__init__`` against the class itself; properties have none)."""
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    out = []
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
            out.append(
                (node.name, getattr(flatfall._core, node.name), _stub_parameters(node, False))
            )
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            cls = getattr(flatfall._core, node.name)
            if issubclass(cls, BaseException):
                continue
            for item in node.body:
                if not isinstance(item, ast.FunctionDef) or "property" in _decorators(item):
                    continue
                if item.name == "__init__":
                    out.append((f"{node.name}()", cls, _stub_parameters(item, True)))
                elif not item.name.startswith("__"):
                    static = "staticmethod" in _decorators(item)
                    runtime = getattr(cls, item.name)
                    out.append(
                        (f"{node.name}.{item.name}", runtime, _stub_parameters(item, not static))
                    )
    return out


@pytest.mark.parametrize(
    ("name", "runtime", "stub"), [pytest.param(*s, id=s[0]) for s in stub_signatures()]
)
def test_stub_signature_matches_the_runtime(name, runtime, stub):
    """Parameter names, kinds and defaults of every public stub signature equal the runtime
    object's (``inspect.signature``); a stub default of ``...`` only says there is one."""
    got = _runtime_parameters(runtime)
    if inspect.ismethoddescriptor(runtime) or inspect.isfunction(runtime):
        # An unbound method: the runtime signature names self (or cls) first.
        got = got[1:] if got and got[0][0] in ("self", "cls", "$self") else got
    assert [(n, k) for n, k, _ in got] == [(n, k) for n, k, _ in stub], name
    for (n, _, default), (_, _, want) in zip(got, stub):
        if default is Ellipsis and isinstance(runtime, type):
            # A default PyO3 cannot print (an expression of the core's Default): it is the
            # value an instance made without arguments has.
            default = getattr(runtime(), n)
        if want is Ellipsis:
            assert default is not inspect.Parameter.empty, f"{name}: {n} has no default"
        else:
            assert default == want and type(default) is type(want), (name, n, default, want)


def test_the_signature_test_sees_a_wrong_default():
    def f(a, *, b=2): ...

    fn = ast.parse("def f(a, *, b=3): ...").body[0]
    assert _runtime_parameters(f) != _stub_parameters(fn, False)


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
