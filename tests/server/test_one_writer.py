"""One writer of the link (issue 22): no module of the application other than the writer
(``app/server/writer.py``) calls, or takes hold of, a sending method of the arm's link.

The sending methods are read from the link itself: every public method of ``ArmLink`` whose
body reaches the wire (``_command``, ``_submit``, a connection's ``write``/``write_now``).
Each module's AST is walked and every expression that is the link is resolved: an attribute
or a name called ``link``/``_link``, a name bound to one (``link = self.ctl.link``, also
through a chain of names), and what a link factory returns (``_make_link(...)``,
``self._link_factory(...)``). Any attribute of such an expression that is a sending method
(called or passed on as a bound method), or ``getattr`` of one by name, is a violation.
The link package itself (``app/link/``: the driver, the simulated arm, the probe that opens
a port before it is the link) is the link, not its user.
"""

from __future__ import annotations

import ast
from pathlib import Path

APP = Path(__file__).resolve().parents[2] / "app"
WRITER = APP / "server" / "writer.py"
WIRE_CALLS = {"_command", "_submit", "write", "write_now"}


def sending_methods() -> set[str]:
    tree = ast.parse((APP / "link" / "driver.py").read_text())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "ArmLink")
    out = set()
    for fn in cls.body:
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)) or fn.name[0] == "_":
            continue
        for node in ast.walk(fn):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr in WIRE_CALLS
            ):
                out.add(fn.name)
    return out


SEND = sending_methods()


def _is_link_name(name: str) -> bool:
    return name.lstrip("_") == "link" or (name.endswith("_link") and not name.startswith("is"))


class _Finder(ast.NodeVisitor):
    """Scope by scope (module, each function): which names hold the link, which expressions
    reach a sending method of it."""

    def __init__(self) -> None:
        self.hits: list[tuple[int, str]] = []
        self.aliases: list[set[str]] = [set()]

    def _is_link(self, node: ast.AST) -> bool:
        if isinstance(node, ast.Attribute):
            return _is_link_name(node.attr)
        if isinstance(node, ast.Name):
            return _is_link_name(node.id) or any(node.id in s for s in self.aliases)
        if isinstance(node, ast.Call):  # a factory: _make_link(...), self._link_factory(...)
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            return "link" in name.lower() and "listener" not in name.lower()
        if isinstance(node, ast.Await):
            return self._is_link(node.value)
        return False

    def _scope(self, node: ast.AST) -> None:
        self.aliases.append(set())
        args = getattr(node, "args", None)
        if isinstance(args, ast.arguments):
            for a in [*args.posonlyargs, *args.args, *args.kwonlyargs]:
                if _is_link_name(a.arg):
                    self.aliases[-1].add(a.arg)
        # bindings first, to a fixed point (an alias of an alias)
        for _ in range(3):
            for sub in ast.walk(node):
                if isinstance(sub, (ast.Assign, ast.AnnAssign, ast.NamedExpr)):
                    targets = sub.targets if isinstance(sub, ast.Assign) else [sub.target]
                    if sub.value is not None and self._is_link(sub.value):
                        for t in targets:
                            if isinstance(t, ast.Name):
                                self.aliases[-1].add(t.id)
                elif isinstance(sub, (ast.With, ast.AsyncWith)):
                    for item in sub.items:
                        if isinstance(item.optional_vars, ast.Name) and self._is_link(
                            item.context_expr
                        ):
                            self.aliases[-1].add(item.optional_vars.id)
        self.generic_visit(node)
        self.aliases.pop()

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _scope

    def visit_Module(self, node: ast.Module) -> None:
        self._scope(node)

    def visit_Attribute(self, node: ast.Attribute) -> None:
        if node.attr in SEND and self._is_link(node.value):
            self.hits.append((node.lineno, f"{ast.unparse(node)}"))
        self.generic_visit(node)

    def visit_Call(self, node: ast.Call) -> None:
        f = node.func
        if isinstance(f, ast.Name) and f.id == "getattr" and len(node.args) >= 2:
            obj, name = node.args[0], node.args[1]
            if self._is_link(obj) and not (
                isinstance(name, ast.Constant) and name.value not in SEND
            ):
                self.hits.append((node.lineno, ast.unparse(node)))
        self.generic_visit(node)


def find(source: str) -> list[tuple[int, str]]:
    finder = _Finder()
    finder.visit(ast.parse(source))
    return finder.hits


def test_the_sending_methods_are_read_from_the_link():
    assert {"estop", "jog", "halt", "gripper", "power_up", "set_speed", "clear", "command"} <= SEND
    assert {"query_status", "move"} <= SEND
    assert not SEND & {"add_listener", "start", "close", "take_restart", "wait_connected"}


def test_the_finder_sees_every_way_of_reaching_the_link():
    """The detector is not vacuous: each of these is found."""
    cases = {
        "async def f(self):\n    await self.ctl.link.command('$T 1 2')": 1,
        "async def f(self):\n    link = self.ctl.link\n    await link.command('$S')": 1,
        "def f(ctl):\n    a = ctl.link\n    b = a\n    b.estop()": 1,
        "def f(ctl):\n    send = ctl.link.halt\n    return send": 1,
        "def f(self):\n    getattr(self.link, 'jog')([0] * 5)": 1,
        "def f(self, name):\n    getattr(self._link, name)()": 1,
        "def f(s):\n    l = s._link_factory('sim', 1)\n    l.gripper(3)": 1,
        "def f(link):\n    link.set_speed(4)": 1,
        "def f(self):\n    self.lock.release(1)\n    self.core.estop(0)\n    self.link.state": 0,
    }
    for src, n in cases.items():
        assert len(find(src)) == n, (src, find(src))


def test_the_writer_is_the_only_module_that_sends_to_the_link():
    writer_hits = find(WRITER.read_text())
    assert {h[1].rsplit(".", 1)[-1].split("(")[0] for h in writer_hits} >= {
        "jog", "halt", "gripper", "clear", "power_up", "command", "estop", "set_speed",
        "query_status",
    }  # fmt: skip
    modules = [p for p in APP.rglob("*.py") if "link" not in p.relative_to(APP).parts[:1]]
    assert len(modules) > 30
    bad = {}
    for path in modules:
        if path == WRITER:
            continue
        hits = find(path.read_text())
        if hits:
            bad[str(path.relative_to(APP))] = hits
    assert bad == {}, f"only app/server/writer.py may send to the link: {bad}"


def test_only_the_controller_holds_the_safety_core():
    """No other module reads or writes the core's state: they ask the controller, whose
    public reads (``mode``, ``setpoint``, ``target``, ``activity()``...) are copies."""
    bad = {}
    for path in APP.rglob("*.py"):
        if path.name in ("controller.py", "safety_core.py"):
            continue
        tree = ast.parse(path.read_text())
        hits = [
            (n.lineno, ast.unparse(n))
            for n in ast.walk(tree)
            if (isinstance(n, ast.Attribute) and n.attr == "core")
            or (isinstance(n, ast.Name) and n.id == "SafetyCore")
        ]
        if hits:
            bad[str(path.relative_to(APP))] = hits
    assert bad == {}, bad
