"""Code metrics of a taskspace tree: lines, EnvConfig fields, recipe keys, longest functions, import cycles.

    python benchmarks/code_metrics.py TREE      # TREE: a checkout (e.g. a `git worktree add` of an older commit)

Import cycles count module-level and function-level imports (not those under `if TYPE_CHECKING:`);
the last line lists the module-level strongly connected components.
"""
import ast, os, sys, subprocess, json, dataclasses, importlib
tree = sys.argv[1]
os.chdir(tree); sys.path.insert(0, tree)
def lines(folder):
    n = 0
    for root, _, files in os.walk(folder):
        for f in files:
            if f.endswith(".py"):
                n += sum(1 for _ in open(os.path.join(root, f)))
    return n
out = {"tscli_lines": lines("tscli"), "env_lines": lines("tscli/env")}
from tscli.env.config import EnvConfig
def count(cls, nested=False):
    n = 0
    for f in dataclasses.fields(cls):
        t = f.type if not isinstance(f.type, str) else None
        n += 1
    return n
ec = EnvConfig()
out["EnvConfig_fields"] = len(dataclasses.fields(EnvConfig))
def leafs(obj):
    n = 0
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            n += leafs(v)
        elif isinstance(v, list) and v and dataclasses.is_dataclass(v[0]):
            n += leafs(v[0])
        elif isinstance(v, dict) and v and all(dataclasses.is_dataclass(x) for x in v.values()):
            n += 1  # a term table counts as one key here; its terms are listed below
        else:
            n += 1
    return n
out["EnvConfig_leaf_fields"] = leafs(ec)
from tscli.recipe.layout import all_keys
out["recipe_leaf_keys"] = len(all_keys())
# longest functions
longest = []
for root, _, files in os.walk("tscli"):
    for f in files:
        if f.endswith(".py"):
            p = os.path.join(root, f); src = open(p).read()
            for node in ast.walk(ast.parse(src)):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    longest.append((node.end_lineno - node.lineno + 1, f"{p}:{node.name}"))
longest.sort(reverse=True)
out["longest_functions"] = longest[:6]
src = open("tscli/env/reach_env.py").read()
for node in ast.walk(ast.parse(src)):
    if isinstance(node, ast.FunctionDef) and node.name == "step":
        out["ReachEnv.step_lines"] = node.end_lineno - node.lineno + 1
out["reach_env_cfg_reads"] = src.count("cfg.")
# import graph, module level and function level
mods = {}
for root, _, files in os.walk("tscli"):
    for f in files:
        if f.endswith(".py"):
            p = os.path.join(root, f)
            name = p[:-3].replace("/", ".").replace(".__init__", "")
            mods[name] = p
graph = {m: set() for m in mods}
def runtime_nodes(tree):
    """Every node except those under `if TYPE_CHECKING:`."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING":
            continue
        yield node
        stack.extend(ast.iter_child_nodes(node))
for m, p in mods.items():
    for node in runtime_nodes(ast.parse(open(p).read())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("tscli"):
            tgt = node.module
            if tgt in mods: graph[m].add(tgt)
            for a in node.names:
                if f"{tgt}.{a.name}" in mods: graph[m].add(f"{tgt}.{a.name}")
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name in mods: graph[m].add(a.name)
def pkg(m): return ".".join(m.split(".")[:2])
# package-level cycles
pg = {}
for m, ts in graph.items():
    for t in ts:
        if pkg(m) != pkg(t): pg.setdefault(pkg(m), set()).add(pkg(t))
cycles = set()
def dfs(start, node, path):
    for n in pg.get(node, ()):
        if n == start: cycles.add(tuple(sorted(path)))
        elif n not in path and len(path) < 6: dfs(start, n, path + [n])
for p0 in pg: dfs(p0, p0, [p0])
out["package_import_cycles"] = sorted(cycles)
print(json.dumps(out, indent=1))
# module-level cycles (any import, including inside functions)
import itertools
index = {}
def scc(graph):
    idx, low, stack, on, res, counter = {}, {}, [], set(), [], [0]
    sys.setrecursionlimit(10000)
    def strong(v):
        idx[v] = low[v] = counter[0]; counter[0] += 1; stack.append(v); on.add(v)
        for w in graph.get(v, ()):
            if w not in idx:
                strong(w); low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], idx[w])
        if low[v] == idx[v]:
            comp = []
            while True:
                w = stack.pop(); on.discard(w); comp.append(w)
                if w == v: break
            if len(comp) > 1: res.append(sorted(comp))
    for v in graph:
        if v not in idx: strong(v)
    return res
# drop edges from a module to its own package __init__ (importing a package's submodule runs __init__)
mg = {m: {t for t in ts if not m.startswith(t + ".")} for m, ts in graph.items()}
print("module_cycles:", json.dumps(scc(mg)))
