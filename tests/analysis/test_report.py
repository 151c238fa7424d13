"""The report draws its figures on their own Agg canvases: the user's plotting setup is left alone."""
from __future__ import annotations

import subprocess
import sys
import textwrap

from tests.conftest import REPO


def test_building_a_report_keeps_the_users_backend_and_pyplot_unloaded():
    script = textwrap.dedent("""
        import sys
        from types import SimpleNamespace
        import matplotlib
        matplotlib.use("svg")
        from fullfield.analysis.pipeline import AnalysisSettings
        from fullfield.analysis.pipeline.report import build_report
        import fullfield.analysis.pipeline.cli  # the command's module too
        outputs = {"update": {"camera": {"cost_history": [3.0, 2.0, 1.5]}}}
        result = SimpleNamespace(outputs=outputs, summary={}, run_id="0" * 32)
        figures, page = build_report(SimpleNamespace(label="t"), AnalysisSettings(), result)
        assert figures["convergence"][:8] == b"\\x89PNG\\r\\n\\x1a\\n", "not a PNG"
        assert "data:image/png;base64," in page
        print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
    """)
    proc = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["svg", "False"]
