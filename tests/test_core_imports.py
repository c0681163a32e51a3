"""Optional imports kept out of the jobs (collector.core.imports), and what replaced a
library call that imported one (quat.align_vectors)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from collector.core import quat


def _python(code: str) -> str:
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_a_module_is_unimportable_inside_the_block_and_importable_after() -> None:
    out = _python(
        """
        import sys
        from collector.core.imports import without
        with without("colorsys"):
            try:
                import colorsys
                print("imported")
            except ImportError:
                print("refused")
        import colorsys
        print(colorsys.rgb_to_hsv(1, 0, 0), "colorsys" in sys.modules)
        """
    )
    assert out.splitlines() == ["refused", "(0.0, 1.0, 1) True"]


def test_a_module_imported_already_is_left_alone() -> None:
    out = _python(
        """
        import colorsys
        from collector.core.imports import without
        with without("colorsys"):
            import colorsys
            print(colorsys.__name__)
        """
    )
    assert out == "colorsys"


def test_arrow_builds_arrays_without_pandas_and_still_converts_pandas_objects() -> None:
    out = _python(
        """
        import sys
        import numpy as np, pyarrow as pa
        from collector.core.imports import arrow_without_pandas
        arrow_without_pandas()
        a = pa.array(np.arange(3.0))
        t = pa.table({"x": a})
        print("pandas" in sys.modules, t.column("x").to_numpy().tolist())
        import pandas as pd
        print(pa.array(pd.Series([1.5, 2.5])).type, pa.array(pd.Categorical(["a", "b"])).type)
        print(t.to_pandas()["x"].tolist())
        """
    )
    lines = out.splitlines()
    assert lines[0] == "False [0.0, 1.0, 2.0]"
    assert lines[1].startswith("double dictionary<")
    assert lines[2] == "[0.0, 1.0, 2.0]"


def test_before_pyarrow_is_imported_the_shim_is_told_once_it_is() -> None:
    """Called before pyarrow's import (a command refused for its options never imports it),
    the function waits for it; called again, it adds nothing."""
    out = _python(
        """
        import sys
        from collector.core.imports import arrow_without_pandas
        before = len(sys.meta_path)
        arrow_without_pandas()
        arrow_without_pandas()
        print("pyarrow" in sys.modules, len(sys.meta_path) - before)
        import numpy as np, pyarrow as pa
        pa.array(np.arange(3.0))
        arrow_without_pandas()
        print("pandas" in sys.modules)
        """
    )
    waiting, after = out.splitlines()
    assert waiting == "False 1" and after == "False"


@pytest.mark.parametrize("n", [3, 40, 5000])
def test_align_vectors_is_numpy_quaternions_davenport_to_the_bit(n: int) -> None:
    import quaternion

    rng = np.random.default_rng(n)
    for _ in range(20):
        src = rng.normal(size=(n, 3))
        q = quat.normalize(rng.normal(size=4))
        dst = quat.rotate(q, src) + 0.05 * rng.normal(size=(n, 3))
        ours = quat.align_vectors(src, dst)
        ref = quaternion.as_float_array(quaternion.optimal_alignment_in_Euclidean_metric(dst, src))
        assert np.array_equal(ours, ref)  # the outputs that depend on it stay the same


def test_align_vectors_recovers_a_rotation_exactly_from_clean_vectors() -> None:
    rng = np.random.default_rng(7)
    q = quat.normalize(np.array([0.3, -0.5, 0.2, 0.8]))
    src = rng.normal(size=(100, 3))
    found = quat.align_vectors(src, quat.rotate(q, src))
    np.testing.assert_allclose(quat.to_matrix(found), quat.to_matrix(q), atol=1e-12)
