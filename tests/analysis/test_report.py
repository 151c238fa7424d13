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
        import numpy as np
        from fullfield.analysis.pipeline.outputs import RouteUpdate, StageOutputs, UpdateOutput
        from fullfield.analysis.pipeline.runner import RunResult
        x = np.linspace(0.01, 0.49, 10)
        route = RouteUpdate(element_centres=x, height=np.full(10, 0.02), E=np.full(10, 190e9), iterations=2,
                            stop_reason="cost", cost_history=np.array([3.0, 2.0, 1.5]),
                            frequencies_updated=np.array([300.0]), frequencies_measured=np.array([300.0]),
                            mac_matrix_initial=np.ones((1, 1)), mac_matrix_final=np.ones((1, 1)),
                            mac_initial=np.ones(1), mac_final=np.ones(1), fe_positions=x,
                            fe_shapes=np.sin(x)[None], E_global=190e9)
        update = UpdateOutput(accelerometer_positions=x[:2], modes_used=np.array([0]),
                              suspension_modes=np.array([], int), fe_initial_frequencies=np.array([300.0]),
                              modes_reason="1 elastic mode paired", camera=route)
        result = RunResult(StageOutputs(update=update), {}, [], {}, {})
        beam = SimpleNamespace(height=0.02, length=0.5, E=190e9)
        inputs = SimpleNamespace(label="t", identity="", truth=None, structure=beam)
        figures, page = build_report(inputs, AnalysisSettings(), result)
        assert figures["convergence"][:8] == b"\\x89PNG\\r\\n\\x1a\\n", "not a PNG"
        assert "data:image/png;base64," in page
        print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
    """)
    proc = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["svg", "False"]
