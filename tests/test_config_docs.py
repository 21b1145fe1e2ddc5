"""Config field docs are reference, not history: one line each (what, unit, range), no dates or measured
figures. Checked on every dataclass named *Config (and the launcher's Suite / NodeSpec) in the packages."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("bags", "fusion_nodes", "recon_nodes")
HISTORY = re.compile(r"20\d\d-\d\d|\d+(\.\d+)? ?dB|PCK|\d(\.\d+)? -> \d|docs/history")


def _config_field_docs():
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).glob("seafuse_*/**/*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if not isinstance(node, ast.ClassDef) or not (
                    node.name.endswith("Config") or node.name in ("Suite", "NodeSpec")
                ):
                    continue
                for field, doc in zip(node.body, node.body[1:]):
                    text = (
                        doc.value.value if isinstance(doc, ast.Expr) and isinstance(doc.value, ast.Constant) else None
                    )
                    if isinstance(field, ast.AnnAssign) and isinstance(text, str):
                        yield f"{path.relative_to(ROOT)}:{doc.lineno} {node.name}.{field.target.id}", text


def test_config_field_docs_are_one_line_without_history():
    docs = list(_config_field_docs())
    assert len(docs) > 300, "the walk must find the packages' config fields"
    multi = [where for where, doc in docs if "\n" in doc.strip()]
    history = [f"{where}: {doc}" for where, doc in docs if HISTORY.search(doc)]
    assert not multi, multi
    assert not history, history
